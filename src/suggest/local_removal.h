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
  int stride = 8;      // the context: every stride-th model sample (375 of 3000; >= 1)
  // Probes: every probe_stride-th context sample (>= 1) gets its signatures made (from the whole
  // context) and matched; the gain is the probes' mean. The context is what a probe's spin
  // image sees, so it keeps its density while the work halves. LPSB part completion (304
  // models), hit@4 / hit@12 / novelty@12: all 1056 tests, probe stride 1 (every context
  // sample) 0.7235 / 0.8646 / 0.7853, 2 0.7206 / 0.8646 / 0.7846; 300 tests 1 0.710 / 0.860 /
  // 0.778, 2 0.710 / 0.860 / 0.777, 3 0.707 / 0.857 / 0.775 (context stride 12 with every
  // sample a probe 0.697 / 0.853 / 0.774, 16 0.703 / 0.853 / 0.775). Median query (300 tests, 2
  // cores) 0.72 s at 1, 0.61 s at 2; the server's page for Airplane/61 1.00 s -> 0.88 s. Also
  // tried (300 tests, partial_weight 1: 0.717 / 0.860 / 0.776): the gain over the probes of the
  // other tested candidates only (the segments whose scores are in doubt), weight 50 0.710 /
  // 0.867 / 0.770, 20 0.710 / 0.867 / 0.771; the probes weighted by how poorly they matched
  // with the whole context, (1 - score / highest)^1 0.713 / 0.860 / 0.775, ^3 0.703 / 0.857 /
  // 0.774.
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
// segments.size() signature sets of its n / probe_stride probes (O(n) each, plus a fixed cost
// per probe that dominates at this size: 375 samples take 3.0 ms, 3000 take 48 ms), and as many
// matches: with 4 segments at stride 8 the cue took 28 ms of one core per examined model with
// every sample a probe, and took LPSB's median query from 0.46 to 0.66 s on 2 cores (the
// session 16 machine); probe stride 2 halves the signatures and the matches.
std::vector<float> local_removal_gains(const SampleSet& samples, const std::vector<int>& sample_segment,
                                       const std::vector<int>& segments, const CorrespondenceIndex& query,
                                       const LocalSignatureOptions& local, const LocalRemovalOptions& options = {});

}  // namespace inspire
