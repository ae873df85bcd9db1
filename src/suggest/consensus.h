// Cross-model consensus of part novelty (not in the paper). The retrieved models of a page are
// mostly of one kind, and their parts correspond to each other: a part the query lacks is
// missing from the query in every model that has it. One model's segment scores are noisy (a
// leg of an ant can look as unmatched as its antenna), but the noise differs from model to
// model, so each segment's novelty is blended with the novelty of its counterparts in the other
// models, found by the same local-signature correspondence (paper section 3.2) between the
// models themselves. Query independent, so SuggestionLibrary keeps the model-to-model results.
#pragma once

#include <functional>
#include <vector>

#include "descriptors/histogram_pyramid.h"
#include "descriptors/local_signature.h"

namespace inspire {

// Measured on LPSB part completion (304 models, suggest defaults otherwise), hit@4 / hit@12 /
// novelty@12. All 1056 tests: off 0.720 / 0.865 / 0.763; on 0.724 / 0.861 / 0.777 (median page
// 0.55 s with the pairs kept); without the shape weighting (shape_power 0) 0.718 / 0.860 / 0.771.
// shape_power on 300 tests (0: 0.717 / 0.867 / 0.766): 1 0.720 / 0.867 / 0.768, 2 0.720 / 0.867 /
// 0.770, 3 0.717 / 0.867 / 0.771, 6 0.723 / 0.867 / 0.775, 10 0.717 / 0.863 / 0.774.
// Sharpening the counterparts otherwise lost hits: the geometric mean of a pair's two directions
// 0.713 / 0.853 / 0.766 (300 tests, no shape weighting), a refinement through third models
// 0.65 / 0.80 / 0.785 (100 tests, shape_power 2 0.68 / 0.83 / 0.783); stride 18 0.65 / 0.81 /
// 0.770 (100 tests, no shape weighting: 0.68 / 0.83 / 0.778). The rest was measured without the
// shape weighting: all 1056 tests without min_partners 0.716 / 0.859 / 0.775, without
// min_agreement either 0.712 / 0.860 / 0.773. Those two are for small libraries: on the
// 57-model subset of the real-data floor test (3 models per class, 24 tests) hit@12 / hit@4
// are 17 / 15 of 24 off and on, 15 / 11 without min_partners (16 / 14 with 3), 13 / 10 without
// min_agreement either (min_agreement 0.55 alone keeps 17 / 14 there but loses hits on the
// whole library: 100 tests 0.63 / 0.78 / 0.773). Before min_agreement and min_partners (same-class
// models whose first suggestion is the cut part: 51.6% -> 54.4% on 300 tests), 300 tests: off
// 0.713 / 0.860 / 0.753; on 0.707 / 0.860 / 0.768; agreement_power 4 0.710 / 0.863 / 0.766;
// models 12 0.700 / 0.850 / 0.765; two rounds of blending 0.703 / 0.857 / 0.763; only each
// model's 3 best-agreeing partners 0.687 / 0.843 / 0.768; weight 0.35 0.707 / 0.857 / 0.764,
// weight 0.65 0.683 / 0.840 / 0.767. 100 tests: off 0.65 / 0.82 / 0.759; on 0.68 / 0.83 / 0.778
// (0.782 without min_agreement and min_partners, and then: agreement_power 0 / 4 / 16 0.773 /
// 0.779 / 0.780 novelty, 16 losing hits (0.64 / 0.79); weight 0.6 / 0.75: 0.66 / 0.81 / 0.783,
// 0.62 / 0.78 / 0.781; models 16 0.65 / 0.81 / 0.771; stride 6 0.65 / 0.81 / 0.778, at four times the cost). The same blend
// over perfect counterparts (the ground-truth labels, same-class models only) would take the
// share of same-class models with the cut part among their segments whose most novel segment
// it is from 62% to 73% (300 tests). On whole pages that buys little: replayed on the same
// pages at the current defaults (300 tests, the blend recomputed from each model's own order
// and the kept affinities; it reproduces every order of the run), the affinities' counterparts
// of a same-class segment carry its own label 63% of their share; with perfect counterparts in
// their place the page gives 0.720 / 0.857 / 0.786 against 0.710 / 0.860 / 0.777 (off: 0.717 /
// 0.867 / 0.766), weight 0.7 0.707 / 0.843 / 0.793, 0.9 0.693 / 0.833 / 0.794; re-weighting
// the counterparts (their shares to the power 0.5, 2 or 3) 0.776 at best. The models' errors
// are the query's (a part next to the cut or like the cut part looks missing in most models
// at once), so agreement between models cannot undo them.
struct ConsensusOptions {
  float weight = 0.5f;       // share of a segment's novelty taken from its counterparts (0: off)
  int models = 10;           // the first this many models of the walk take part (< 2: off)
  int stride = 12;           // models are matched on every stride-th sample (250 of 3000)
  float agreement_power = 8;  // a partner model counts by (its pair's agreement)^power: models
                              // of another kind agree less and should count much less
  float min_agreement = 0.5f;  // partners agreeing less do not count (LPSB pairs: same class
                               // median 0.55, other classes 0.46)
  int min_partners = 4;        // a model with fewer partners agreeing that well keeps its own
                               // order (a small library has few models of each kind)
  float shape_power = 6;       // a counterpart's share is weighted by (the two segments' shape
                               // similarity)^shape_power (shape_weighted; 0: off)
};

// How the segments of model A correspond to those of model B.
struct SegmentAffinity {
  float agreement = 0;       // mean best-match correspondence of A's matched samples in B, [0, 1]
  int rows = 0;              // A's segments
  int cols = 0;              // B's segments + 1 (the last: B samples outside any segment)
  std::vector<float> share;  // rows by cols, row-major: share of each A segment's matches
                             // (weighted by their correspondence) that land in each B segment;
                             // a row sums to 1, or to 0 for a segment without subsampled samples
  float at(int r, int c) const { return share[static_cast<std::size_t>(r) * static_cast<std::size_t>(cols) + static_cast<std::size_t>(c)]; }
};

// One model as the consensus sees it: signatures and segment labels of the same samples
// (every stride-th of the model's: consensus_samples).
struct ConsensusSamples {
  LocalSignatures local;          // n signatures
  std::vector<int> segment;       // n segment labels (< 0 or >= the model's segments: none)
  int num_segments = 0;
};

// Every `stride`-th sample of a model (stride < 1 is taken as 1). Throws InputError when
// `segment` does not have one label per signature.
ConsensusSamples consensus_samples(const LocalSignatures& local, const std::vector<int>& segment, int num_segments, int stride);

// Exact correspondence (descriptors/local_signature.h's pyramid matches) of every sample of A to
// B, tallied by segment. One thread. Throws InputError for signatures of other settings. The
// one-way reference (tests, benchmarks); the library makes pairs with segment_affinities.
SegmentAffinity segment_affinity(const ConsensusSamples& a, const ConsensusSamples& b);

// Both directions of a pair from one pass over its correspondences (the correspondence of two
// samples is symmetric): the same results as segment_affinity(a, b) and segment_affinity(b, a)
// at half their cost. One thread. Throws InputError for signatures of other settings.
struct SegmentAffinityPair {
  SegmentAffinity ab;  // A's segments to B's
  SegmentAffinity ba;  // B's segments to A's
};
SegmentAffinityPair segment_affinities(const ConsensusSamples& a, const ConsensusSamples& b);

// `affinity` (A to B) with each share of a segment s of A in a segment t of B multiplied by
// (signature_similarity of their segment shapes)^power, 0.5 for a segment without a shape, and
// each row normalized again; the share outside B's segments is not weighted. shapes_a and
// shapes_b: SuggestionLibrary::segment_shapes of A and B (one per segment); an affinity of other
// sizes comes back as it is.
SegmentAffinity shape_weighted(const SegmentAffinity& affinity, const std::vector<Signature>& shapes_a,
                               const std::vector<Signature>& shapes_b, float power);

// Blended novelty. novelty[k][s]: segment s of model k (>= 0, higher: more likely missing from
// the query, 0 for what the query evidently has). affinity(a, b) for a != b gives A's
// correspondence to B, or null when the pair does not take part. Returns, per model and
// segment, (1 - weight) * own + weight * (the partners' novelty of its counterparts, each
// partner weighted by agreement^agreement_power; partners below min_agreement left out, and a
// model with fewer than min_partners of them left as it is); a segment no partner sees keeps
// its own.
std::vector<std::vector<float>> consensus_novelty(const std::vector<std::vector<float>>& novelty,
                                                  const std::function<const SegmentAffinity*(int a, int b)>& affinity,
                                                  const ConsensusOptions& options);

}  // namespace inspire
