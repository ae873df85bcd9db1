// Local removal cue (not in the paper; the local counterpart of the D3 removal cue of
// library/removal_d3.h). A query that is "this model minus a part" lacks that part in every
// sample's global context: the spin images of the query's samples (descriptors/
// local_signature.h, paper section 3.2) have no mass where the part would be. So if the model's
// own samples, their local signatures made again without segment s, match the query better
// than with it, the query is likely the model without s. The gain of s is how much better, on
// average, the samples outside s match the query once s is gone.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "descriptors/local_signature.h"
#include "search/correspondence.h"

namespace inspire {

struct LocalRemovalOptions {
  // The order of a model's candidates takes exp(-weight * gain) into their scores (as the D3
  // removal cue; 0: off). Measured on LPSB part completion: see SuggestOptions::local_removal.
  float weight = 50.0f;
  int candidates = 4;  // the lowest-scored segments below the relative threshold that get the test
  int stride = 8;      // signatures of every stride-th model sample (375 of 3000; >= 1)
};

// Removal gains of `segments` of one model against one query. samples: the model's N samples
// (unit cube, with SDF); sample_segment: N segment labels; query: the query's correspondence
// index; local: the settings of the library's and the query's local signatures. The model's every `stride`-th sample
// gets local signatures made from that subsample (normals oriented outward, as the library's),
// and once more for each segment s from the subsample without s's samples; gain[k] = mean
// correspondence score of the subsample outside segments[k] with its own signatures minus the
// same samples' mean with the whole subsample's (positive: the query looks like the model
// without that segment). 0 for a segment that leaves fewer than 16 samples or has none in the
// subsample. Runs on the calling thread; `query` is only read (safe from several threads at
// once). Cost: 1 + segments.size() signature sets of 3000 / stride samples (O(n^2) each) and as
// many matches: with 4 segments at stride 8 it took LPSB's median query from 0.46 to 0.66 s on
// 2 cores (0.73 s at stride 6), about 20 ms of one core per examined model.
std::vector<float> local_removal_gains(const SampleSet& samples, const std::vector<int>& sample_segment,
                                       const std::vector<int>& segments, const CorrespondenceIndex& query,
                                       const LocalSignatureOptions& local, const LocalRemovalOptions& options = {});

}  // namespace inspire
