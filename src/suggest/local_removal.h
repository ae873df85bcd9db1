// Local removal cue (not in the paper; the local counterpart of the D3 removal cue of
// library/removal_d3.h). A query that is "this model minus a part" lacks that part in every
// sample's global context: the spin images of the query's samples (descriptors/
// local_signature.h, paper section 3.2) have no mass where the part would be. So if the model's
// own samples, their local signatures made again without segment s, match the query better
// than with it, the query is likely the model without s. The gain of s is how much better, on
// average, the samples outside s match the query once s is gone. Measured:
// docs/experiments/suggestion.md.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "descriptors/local_signature.h"
#include "search/correspondence.h"

namespace inspire {

struct LocalRemovalOptions {
  // The order of a model's candidates takes exp(-weight * gain) into their scores (0: off).
  float weight = 50.0f;
  int candidates = 4;  // the lowest-scored segments below the relative threshold that get the test
  int stride = 8;      // the context: every stride-th model sample (375 of 3000; >= 1)
  // Probes: every probe_stride-th context sample (>= 1) gets its signatures made (from the whole
  // context) and matched; the gain is the probes' mean (the context keeps its density).
  int probe_stride = 2;
};

// Removal gains of `segments` of one model against one query. samples: the model's N samples
// (unit cube, with SDF); sample_segment: N segment labels; query: the query's correspondence
// index; local: the settings of the library's and the query's local signatures. The context,
// the model's every `stride`-th sample, has its normals oriented outward once (as the
// library's); its probes get local signatures made from the whole context, and once more for
// each segment s from the context without s's samples; gain[k] = mean correspondence score of
// the probes outside segments[k] with the signatures made without it minus the same probes'
// mean with the whole context's (positive: the query looks like the model without that
// segment). 0 for a segment that leaves fewer than 16 context samples or no probe, or has none
// in the context. Runs on the calling thread; `query` is only read (safe from several threads
// at once). Cost: one orientation of the context (O(n^2), n = 3000 / stride) and 1 +
// segments.size() signature sets of its n / probe_stride probes, and as many matches (measured:
// docs/experiments/suggestion.md).
std::vector<float> local_removal_gains(const SampleSet& samples, const std::vector<int>& sample_segment,
                                       const std::vector<int>& segments, const CorrespondenceIndex& query,
                                       const LocalSignatureOptions& local, const LocalRemovalOptions& options = {});

}  // namespace inspire
