// The suggestion engine's tuned constants (SuggestOptions::tuning): chosen by measuring LPSB
// part completion, not set by users. What each was measured at, and how to measure it again, is
// in docs/experiments/suggestion.md; every field is reachable without a code edit through
// `inspire eval ... --set key=value` (add_tunables). Not in the paper unless said.
#pragma once

#include <string>

#include "core/tunables.h"
#include "descriptors/local_signature.h"
#include "search/correspondence.h"
#include "suggest/consensus.h"
#include "suggest/local_removal.h"
#include "suggest/query_scale.h"

namespace inspire {

struct SuggestTuning {
  int max_models_scanned = 60;        // give up after this many retrieved models
  int pool = 36;                      // retrieved models MMR may reorder (0: max_models_scanned); the rest by similarity
  float mmr_margin = 1e9f;            // MMR picks only among models this close in similarity to the best left (search/mmr.h)
  float partial_weight = 1.45f;       // partial retrieval: a model gains this times its largest removal gain (0: off)
  float relative_threshold = 0.9f;    // a segment is a candidate below this share of its model's best segment mean
  float model_threshold = 0.6f;       // a model gives suggestions only when its most novel candidate is below this
  float claim_power = 8.0f;           // samples another segment owns count score * (score / owner's)^power (0: plain mean)
  float coverage_power = 1.0f;        // a segment's mean times min(1, query samples owned / expected)^power (0: off)
  float removal_weight = 30.0f;       // candidates ordered by mean * exp(-weight * D3 removal gain) (0: off)
  int removal_stride = 6;             // removal D3s on every stride-th sample (< 1: off)
  float min_segment_share = 0.01f;    // ignore segments smaller than this share of the model
  float max_segment_share = 0.5f;     // ... or larger (the query's body, not a missing part)
  float duplicate_similarity = 0.9f;  // segment signatures at least this similar are duplicates
  bool skip_repeating_models = true;  // a model whose most novel candidate repeats the page gives nothing
  LocalRemovalOptions local_removal;  // the local removal cue (suggest/local_removal.h)
  ConsensusOptions consensus;         // cross-model consensus of the segment order (suggest/consensus.h)
  QueryScaleOptions query_scale;      // the query's scale against the library (suggest/query_scale.h)
  CorrespondenceIndexOptions correspondence;  // approximate search (search/correspondence.h)
  LocalSignatureOptions local;        // must match the library's local signatures (not a --set key)
};

// Binds the approximate search's settings under `prefix` (e.g. "correspondence.").
void add_tunables(Tunables& registry, CorrespondenceIndexOptions& options, const std::string& prefix);

// Binds every field of `tuning` but `local` (fixed by the library's index) under its name,
// nested structs under "local_removal.", "consensus.", "query_scale.", "correspondence.".
void add_tunables(Tunables& registry, SuggestTuning& tuning);

}  // namespace inspire
