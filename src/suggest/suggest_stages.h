// The stages of suggest() (suggest/suggest.h), each with its input and output: retrieve the
// walk of library models (paper section 2, plus partial retrieval), index the query for
// correspondence at its estimated scale (section 3.2, plus suggest/query_scale.h), score one
// model's segments (section 3.3, plus the claim, coverage and removal cues), blend the first
// models' orders by consensus (suggest/consensus.h), and assemble the page (duplicates,
// feedback, the round-robin order). Each stage is deterministic for a given thread count and
// reads the library only (safe from several threads at once for different queries).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "suggest/suggest.h"

namespace inspire {

// ---- retrieve -------------------------------------------------------------------------

struct RetrievalWalk {
  std::vector<int> walk;                         // models to examine in order: MMR over the pool, then by relevance
  std::vector<float> similarity;                 // per library model: D3 similarity, plus the partial lift
  std::vector<std::vector<float>> removal_gain;  // per library model: removal gains (empty: not computed)
};

// Ranks the library by D3 similarity to the query (the excluded model left out), lifts each
// model by partial_weight times its largest removal gain, keeps max_models_scanned and
// diversifies the first `pool` of them by MMR with options.lambda. threads >= 1.
RetrievalWalk retrieve_walk(const SuggestQuery& query, const SuggestionLibrary& library, const SuggestOptions& options,
                            int threads);

// Removal gains from the query's removal D3 and a model's removal signatures (d3 of
// RemovalSignatures): per segment, the similarity without it minus the similarity with it.
std::vector<float> gains_from(const Signature& query_d3, const std::vector<Signature>& removal);

// ---- index the query ------------------------------------------------------------------

// Why a model cannot be used: 0 it can, 1 no segments, 2 local signatures missing or of other
// settings than the query's.
int unusable_reason(const SuggestionLibrary& library, int model, const LocalSignatures& query_local);

struct QueryIndex {
  std::optional<CorrespondenceIndex> index;        // the query's (possibly rescaled) local signatures
  float scale = 1;                                 // the scale they were made at
  std::vector<int> voters;                         // models matched while estimating it (kept when not rescaled)
  std::vector<CorrespondenceResult> voter_matches; // their matches against `index`
};

// The query's correspondence index; with tuning.query_scale.models > 0 the first usable models
// of `walk` are matched and vote on the query's scale, and below the trigger the signatures are
// made again at that scale (placed in the first index's subspaces).
QueryIndex index_query(const SuggestQuery& query, const SuggestionLibrary& library, const std::vector<int>& walk,
                       const SuggestTuning& tuning, int threads);

// ---- score a model --------------------------------------------------------------------

struct SegmentCandidate {
  float score = 0;     // SegmentScore::score
  float relative = 0;  // SegmentScore::relative
  int segment = 0;
  Signature signature;  // its segment shape
};

struct ModelScoring {
  float top = 0;                          // the best-matched segment's mean
  std::vector<SegmentScore> scored;       // every eligible segment
  std::vector<SegmentCandidate> cands;    // set by finish_candidates: below the thresholds, most novel first
  double ms = 0;                          // time of score_model
  int unusable = 0;                       // unusable_reason
  bool unclear = false;                   // candidates dropped by tuning.model_threshold
};

// Mean correspondence score of every segment of `m` given its samples' best matches `cr`
// against a target of `nq` samples, with the claim and coverage factors; -1 for a segment too
// small to judge (fewer than 2 samples, or a share below min_segment_share).
std::vector<float> segment_means(const CorrespondenceResult& cr, int nq, const SuggestionModel& m, const SuggestTuning& tuning);

// Segment scores of library model `model`: its correspondence to the query (`kept` when already
// matched, else matched here on one thread), the means, the removal and local removal factors,
// and the order (log of the highest score over each), most novel first.
ModelScoring score_model(const SuggestionLibrary& library, int model, const QueryIndex& query,
                         const std::vector<float>& removal_gain, const SuggestTuning& tuning,
                         const LocalSignatures& query_local);

// Sorts `scoring` by order and keeps as candidates the segments below relative_threshold that
// have a shape (max_per_model + 4 of them); none when the first is not below model_threshold.
void finish_candidates(ModelScoring& scoring, const SuggestionLibrary& library, int model, const SuggestOptions& options);

// ---- consensus ------------------------------------------------------------------------

// Blends the orders of `scorings` (those of walk[0..n)) with their counterparts' in the others
// (consensus_novelty over the library's kept affinities).
void blend_by_consensus(std::vector<ModelScoring>& scorings, const std::vector<int>& walk, const SuggestionLibrary& library,
                        const ConsensusOptions& options, int threads);

// ---- page -----------------------------------------------------------------------------

// Collects the page model by model in walk order: drops duplicates of earlier suggestions (and
// a model whose most novel candidate is one, with skip_repeating_models) and disliked ones,
// scores the rest for the round-robin order with the feedback, and streams each model's new
// suggestions. Not thread-safe (one per query).
class PageBuilder {
 public:
  // Throws InputError for an unknown id in options.more_like / fewer_like.
  PageBuilder(const SuggestionLibrary& library, const SuggestOptions& options, const std::vector<float>& similarity);
  // Adds the model at 0-based walk position `position`; streams its report and suggestions.
  void add(int model, int position, ModelScoring& scoring, const SuggestionStream& stream);
  int giving() const { return giving_; }  // models that gave suggestions so far
  // The sorted page with ranks and, when it is empty, the reason.
  SuggestResult finish();

 private:
  const SuggestionLibrary& library_;
  const SuggestOptions& options_;
  const std::vector<float>& similarity_;
  std::vector<Signature> liked_, disliked_;
  SuggestResult result_;
  int giving_ = 0, no_segments_ = 0, no_local_ = 0;
};

}  // namespace inspire
