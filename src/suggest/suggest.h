// Part suggestions (paper sections 3 and 4.1; BRIEF.md online steps 2-5): retrieve library
// models of similar gross structure, diversify them, score every sample of each retrieved
// model by its best correspondence to the query, and offer the segments whose mean score is
// low (parts the query lacks). Duplicates of earlier suggestions are dropped by comparing
// segment signatures; the walk goes down the diversified list until `models` models have
// given suggestions.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "descriptors/histogram_pyramid.h"
#include "library/analyze.h"
#include "suggest/suggest_tuning.h"
#include "suggest/suggestion_library.h"

namespace inspire {

// What a user or the UI sets; the tuned constants are SuggestOptions::tuning.
struct SuggestOptions {
  int models = 12;                      // library models that must give suggestions (paper: 12)
  int max_per_model = 4;                // at most this many suggestions from one model
  float lambda = 0.6f;                  // MMR diversity of the retrieval list (1: by relevance only; paper 0.3)
  std::vector<std::string> more_like;   // suggestion ids: prefer suggestions similar to these
  std::vector<std::string> fewer_like;  // suggestion ids: suppress suggestions similar to these
  float feedback_weight = 1.0f;         // strength of more_like / fewer_like on the ranking
  std::int64_t exclude_model = -1;      // leave this library model out (evaluation)
  int threads = 0;                      // retrieved models processed at once (0: TBB's default)
  SuggestTuning tuning;                 // tuned constants (suggest/suggest_tuning.h)
};

// Binds lambda, max_per_model and every field of options.tuning (add_tunables) for --set.
void add_tunables(Tunables& registry, SuggestOptions& options);

// How one segment of a retrieved model scored against the query.
struct SegmentScore {
  int segment = 0;
  float score = 0;     // its mean correspondence times the removal factors (low: novel)
  float relative = 0;  // its mean over the model's best-matched segment's mean: below relative_threshold suggests it
  // What orders the model's suggestions (high first): log(the model's highest score / score),
  // blended with its counterparts' in the other models when the consensus takes the model in.
  float order = 0;
  float local_gain = 0;  // its local removal gain (SuggestTuning::local_removal; 0: not tested)
};

// One suggestion: a segment of a library model.
struct Suggestion {
  std::string id;             // "<model id>.<segment>": stable for a given library
  int model_index = 0;        // position in the library index
  std::int64_t model_id = 0;  // library model id
  int segment = 0;            // segment number in that model
  float score = 0;            // SegmentScore::score (low = novel)
  float novelty = 0;          // 1 - SegmentScore::relative, in [0, 1]
  float retrieval_similarity = 0;  // D3 similarity of its model to the query
  float rank_score = 0;       // what the page is sorted by (higher first)
  int rank = 0;               // 1-based position on the page
  int model_rank = 0;         // position of its model in the diversified retrieval list
  float share = 0;            // share of the model's surface
  std::vector<int> faces;     // the model's faces that make up the segment
  Signature signature;        // the segment's D3 signature (duplicate / feedback tests)
};

struct SuggestModelReport {
  int model_index = 0;
  int model_rank = 0;              // position in the diversified retrieval list (1-based)
  int suggestions = 0;             // how many it gave (0 = rejected)
  double ms = 0;                   // time spent on it
  // Every segment of eligible size in the order of SegmentScore::order (most novel first), and `top`,
  // the best-matched segment's mean: why the model gave what it gave (diagnostics).
  std::vector<SegmentScore> segment_scores;
  float top = 0;
  // Id of the earlier suggestion that its most novel candidate duplicates, when it gave nothing
  // for that reason (SuggestTuning::skip_repeating_models); else empty.
  std::string repeats;
  // True when it gave nothing because its most novel candidate was not below
  // SuggestTuning::model_threshold (nothing clearly missing).
  bool unclear = false;
};

struct SuggestResult {
  std::vector<Suggestion> suggestions;     // ranked page
  std::vector<SuggestModelReport> models;  // every model looked at, in order
  std::string reason;                      // why there are none, when there are none
  float query_scale = 1;                   // the scale the query was matched at (SuggestTuning::query_scale)
  double seconds = 0;                      // wall time
};

// Called as soon as each model is done, with that model's new suggestions (possibly none). The
// first consensus.models models of the walk are done together (each one's order depends on the
// others'), the rest one by one.
using SuggestionStream = std::function<void(const SuggestModelReport&, const std::vector<Suggestion>&)>;

// Query side of the pipeline: samples with SDF and global signatures (analyze_mesh), plus
// the local signatures.
struct SuggestQuery {
  ShapeAnalysis analysis;
  LocalSignatures local;
};
SuggestQuery prepare_query(ShapeAnalysis analysis, const SuggestOptions& options = {});

// Suggestions for `query`. Unknown ids in more_like / fewer_like throw InputError naming the id.
SuggestResult suggest(const SuggestQuery& query, const SuggestionLibrary& library, const SuggestOptions& options = {},
                      const SuggestionStream& stream = {});

// Parses "<model id>.<segment>"; throws InputError for a malformed id or one this library
// does not have.
std::pair<int, int> parse_suggestion_id(const std::string& id, const SuggestionLibrary& library);

// Removal gains (SuggestTuning::removal_weight): for every segment of `model`, the D3
// similarity of `query` to the model's samples without that segment minus the similarity of
// `query` to all of them. Both shapes' D3 (default D3Options) are computed on every
// tuning.removal_stride-th sample, with the SDF values as sampled on the whole shapes.
// Segments outside [min_segment_share, max_segment_share] and shapes without SDF values get 0.
// `query_d3`, when not empty, is the query's D3 on those samples (removal_d3 of the query),
// computed once per query. The model side is library/removal_d3.h's removal_signatures.
std::vector<float> removal_gains(const SampleSet& query, const SuggestionModel& model, const SuggestTuning& tuning = {},
                                 const Signature& query_d3 = {});
// The removal signatures' settings that `tuning` implies (removal_stride and the eligible
// segment shares): what removal_gains and SuggestionLibrary::removal are asked for.
RemovalOptions removal_options(const SuggestTuning& tuning);

}  // namespace inspire
