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

// What was measured: docs/experiments/suggestion.md ("consensus").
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
