#include "suggest/suggest_tuning.h"

namespace inspire {

namespace {

void add_local_removal(Tunables& t, LocalRemovalOptions& o) {
  t.add("local_removal.weight", &o.weight, "candidates' order takes exp(-weight * local removal gain) (0: off)");
  t.add("local_removal.candidates", &o.candidates, "lowest-scored candidates that get the local removal test");
  t.add("local_removal.stride", &o.stride, "its context: every stride-th model sample");
  t.add("local_removal.probe_stride", &o.probe_stride, "every probe_stride-th context sample is matched");
}

void add_consensus(Tunables& t, ConsensusOptions& o) {
  t.add("consensus.weight", &o.weight, "share of a segment's novelty taken from its counterparts (0: off)");
  t.add("consensus.models", &o.models, "the first this many models of the walk take part (< 2: off)");
  t.add("consensus.stride", &o.stride, "models are matched on every stride-th sample");
  t.add("consensus.agreement_power", &o.agreement_power, "a partner counts by its pair's agreement^power");
  t.add("consensus.min_agreement", &o.min_agreement, "partners agreeing less do not count");
  t.add("consensus.min_partners", &o.min_partners, "a model with fewer partners keeps its own order");
  t.add("consensus.shape_power", &o.shape_power, "counterparts weighted by segment shape similarity^power (0: off)");
}

void add_query_scale(Tunables& t, QueryScaleOptions& o) {
  t.add("query_scale.models", &o.models, "first models of the walk whose correspondences vote on the scale (0: off)");
  t.add("query_scale.confident", &o.confident, "share of each model's samples, best matched first, that vote");
  t.add("query_scale.min_distance", &o.min_distance, "sample pairs closer than this on the query do not vote");
  t.add("query_scale.trigger", &o.trigger, "the query is rescaled only below this estimate");
  t.add("query_scale.min_scale", &o.min_scale, "the estimate is clamped to [min_scale, 1]");
  t.add("query_scale.scale_sdf", &o.scale_sdf, "the SDF is scaled too");
}

}  // namespace

void add_tunables(Tunables& t, CorrespondenceIndexOptions& o, const std::string& p) {
  t.add(p + "candidates", &o.candidates, "query samples per library sample re-ranked exactly");
  t.add(p + "rerank_min", &o.rerank_min, "candidates always re-ranked exactly");
  t.add(p + "rerank_margin", &o.rerank_margin, "stop re-ranking this far below the best (< 0: all)");
  t.add(p + "spin_dims", &o.spin_dims, "principal components of the spin-image feature map");
  t.add(p + "hist_dims", &o.hist_dims, "principal components of the SDF-distance feature map");
  t.add(p + "feature_order", &o.feature_order, "frequencies of the homogeneous kernel map (0: Hellinger)");
  t.add(p + "feature_period", &o.feature_period, "sampling period of the homogeneous kernel map");
  t.add(p + "fit_samples", &o.fit_samples, "query samples that fit the principal subspaces (<= 0: all)");
  t.add(p + "seed", &o.seed, "which query samples fit the subspaces");
  t.add(p + "int8_scan", &o.int8_scan, "8-bit scan where the CPU has AVX-512 VNNI");
  t.add(p + "bf16_projection", &o.bf16_projection, "bfloat16 projection where the CPU has AVX-512 BF16");
}


void add_tunables(Tunables& t, SuggestTuning& s) {
  t.add("max_models_scanned", &s.max_models_scanned, "give up after this many retrieved models");
  t.add("pool", &s.pool, "retrieved models MMR may reorder (0: max_models_scanned)");
  t.add("mmr_margin", &s.mmr_margin, "MMR picks only among models this close in similarity to the best left");
  t.add("partial_weight", &s.partial_weight, "partial retrieval weight of a model's largest removal gain (0: off)");
  t.add("relative_threshold", &s.relative_threshold, "candidate below this share of the model's best segment mean");
  t.add("model_threshold", &s.model_threshold, "a model gives suggestions only if its most novel candidate is below this");
  t.add("claim_power", &s.claim_power, "power of the claim of a sample's query match by another segment (0: off)");
  t.add("coverage_power", &s.coverage_power, "power of the coverage factor (0: off)");
  t.add("removal_weight", &s.removal_weight, "weight of the D3 removal gain in the candidates' order (0: off)");
  t.add("removal_stride", &s.removal_stride, "removal D3s on every stride-th sample (< 1: off)");
  t.add("min_segment_share", &s.min_segment_share, "ignore segments smaller than this share of the model");
  t.add("max_segment_share", &s.max_segment_share, "ignore segments larger than this share of the model");
  t.add("duplicate_similarity", &s.duplicate_similarity, "segment signatures at least this similar are duplicates");
  t.add("skip_repeating_models", &s.skip_repeating_models, "a model whose best candidate repeats the page gives nothing");
  add_local_removal(t, s.local_removal);
  add_consensus(t, s.consensus);
  add_query_scale(t, s.query_scale);
  add_tunables(t, s.correspondence, "correspondence.");
}

}  // namespace inspire
