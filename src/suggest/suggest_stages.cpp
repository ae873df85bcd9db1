#include "suggest/suggest_stages.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "core/error.h"
#include "library/removal_d3.h"
#include "search/mmr.h"
#include "suggest/query_scale.h"

namespace inspire {

namespace {

constexpr float kTiny = 1e-6f;  // keeps the logs of zero scores finite

float max_similarity(const Signature& s, const std::vector<Signature>& set) {
  float best = 0;
  for (const Signature& t : set)
    if (s.compatible(t)) best = std::max(best, signature_similarity(s, t));
  return best;
}

std::size_t at(int i) { return static_cast<std::size_t>(i); }

}  // namespace

// ---- retrieve -------------------------------------------------------------------------

std::vector<float> gains_from(const Signature& query_d3, const std::vector<Signature>& removal) {
  std::vector<float> gain(removal.empty() ? 0 : removal.size() - 1, 0.0f);
  if (query_d3.empty() || removal.empty() || removal[0].empty() || !query_d3.compatible(removal[0])) return gain;
  const float base = signature_similarity(query_d3, removal[0]);
  for (std::size_t s = 0; s < gain.size(); ++s)
    if (!removal[s + 1].empty()) gain[s] = signature_similarity(query_d3, removal[s + 1]) - base;
  return gain;
}

RetrievalWalk retrieve_walk(const SuggestQuery& query, const SuggestionLibrary& library, const SuggestOptions& o,
                            int threads) {
  const SuggestTuning& t = o.tuning;
  const LibraryIndex& index = library.index();
  tbb::task_arena arena(std::max(1, threads));
  RetrievalWalk r;
  r.similarity = index.scan(query.analysis.d3);
  std::vector<float>& sim = r.similarity;
  std::vector<int> order;
  for (int i = 0; i < index.size(); ++i)
    if (index.models()[at(i)].id != o.exclude_model) order.push_back(i);
  const auto by_similarity = [&](int a, int b) { return sim[at(a)] > sim[at(b)]; };
  std::stable_sort(order.begin(), order.end(), by_similarity);
  const std::size_t scanned = std::min(order.size(), static_cast<std::size_t>(std::max(1, t.max_models_scanned)));
  const RemovalOptions ro = removal_options(t);
  const Signature query_d3 = t.removal_weight > 0 || t.partial_weight > 0 ? removal_d3(query.analysis.samples, ro.stride) : Signature();
  // Partial retrieval ranks the whole library, so it needs every model's removal gains; the
  // segment order only those of the scanned ones. Computed once here for both.
  const bool partial = t.partial_weight > 0 && !query_d3.empty();
  r.removal_gain.resize(at(index.size()));
  if (!query_d3.empty()) {
    arena.execute([&] {
      tbb::parallel_for(std::size_t{0}, partial ? order.size() : scanned, [&](std::size_t k) {
        r.removal_gain[at(order[k])] = gains_from(query_d3, library.removal(order[k], ro)->d3);
      });
    });
  }
  if (partial) {
    // A model that looks more like the query once one of its segments is gone moves up by that
    // lift, from anywhere in the library.
    for (const int mi : order) {
      float lift = 0;
      for (float g : r.removal_gain[at(mi)]) lift = std::max(lift, g);
      sim[at(mi)] += t.partial_weight * lift;
    }
    std::stable_sort(order.begin(), order.end(), by_similarity);
  }
  order.resize(scanned);
  // MMR reorders the head of the ranking (the `pool` best-ranked models); the rest follow in
  // ranking order.
  const std::size_t pool = std::min(order.size(), static_cast<std::size_t>(t.pool > 0 ? t.pool : t.max_models_scanned));
  const std::vector<int> head(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(pool));
  std::vector<float> relevance;
  for (int i : head) relevance.push_back(sim[at(i)]);
  MmrOptions mmr;
  mmr.lambda = o.lambda;
  mmr.margin = t.mmr_margin;
  mmr.count = static_cast<int>(head.size());
  r.walk = mmr_diversify(head, relevance, [&](int a, int b) { return signature_similarity(index.d3(a), index.d3(b)); }, mmr);
  r.walk.insert(r.walk.end(), order.begin() + static_cast<std::ptrdiff_t>(pool), order.end());
  return r;
}

// ---- index the query ------------------------------------------------------------------

int unusable_reason(const SuggestionLibrary& library, int mi, const LocalSignatures& query_local) {
  const SuggestionModel& m = library.model(mi);
  if (m.num_segments == 0 || static_cast<int>(m.sample_segment.size()) != m.samples.size()) return 1;
  const auto l = library.local(mi);
  return l->size() != m.samples.size() || l->size() == 0 || !l->compatible(query_local) ? 2 : 0;
}

QueryIndex index_query(const SuggestQuery& query, const SuggestionLibrary& library, const std::vector<int>& walk,
                       const SuggestTuning& t, int threads) {
  tbb::task_arena arena(std::max(1, threads));
  CorrespondenceIndexOptions co = t.correspondence;
  co.threads = 1;  // each model's match runs on one thread (models run in parallel)
  co.build_threads = threads;
  QueryIndex q;
  arena.execute([&] { q.index.emplace(query.local, co); });
  const QueryScaleOptions& qs = t.query_scale;
  if (qs.models <= 0) return q;
  for (std::size_t k = 0; k < walk.size() && static_cast<int>(q.voters.size()) < qs.models; ++k)
    if (!unusable_reason(library, walk[k], query.local)) q.voters.push_back(walk[k]);
  q.voter_matches.resize(q.voters.size());
  arena.execute([&] {
    tbb::parallel_for(std::size_t{0}, q.voters.size(), [&](std::size_t k) {
      q.voter_matches[k] = q.index->match(*library.local(q.voters[k]));
    }, tbb::simple_partitioner());
  });
  std::vector<const MatX3f*> positions;
  for (const int mi : q.voters) positions.push_back(&library.model(mi).samples.P);
  const float scale = estimate_query_scale(query.analysis.samples.P, positions, q.voter_matches, qs);
  if (scale < qs.trigger) {
    q.scale = scale;
    q.voters.clear();
    q.voter_matches.clear();
    const SampleSet samples = rescale_samples(query.analysis.samples, scale, qs.scale_sdf);
    // The first index's subspaces serve the rescaled signatures (same shape, nearly the same features).
    arena.execute([&] { *q.index = CorrespondenceIndex(compute_local_signatures(samples, t.local).signatures, *q.index); });
  }
  return q;
}

// ---- score a model --------------------------------------------------------------------

std::vector<float> segment_means(const CorrespondenceResult& cr, int nq, const SuggestionModel& m, const SuggestTuning& o) {
  const auto segs = static_cast<std::size_t>(m.num_segments);
  std::vector<double> sum(segs, 0.0);
  std::vector<int> cnt(segs, 0);
  // Which segment owns each target sample: the one of the model sample matching it best.
  std::vector<float> owner_score;
  std::vector<int> owner_segment;
  if (o.claim_power > 0 || o.coverage_power > 0) {
    owner_score.assign(at(nq), 0.0f);
    owner_segment.assign(at(nq), -1);
    for (int i = 0; i < m.samples.size(); ++i) {
      const int q = cr.best_match[at(i)];
      const float sc = cr.score[at(i)];
      if (q >= 0 && sc > owner_score[at(q)]) {
        owner_score[at(q)] = sc;
        owner_segment[at(q)] = m.sample_segment[at(i)];
      }
    }
  }
  std::vector<int> owned(segs, 0);  // target samples each segment owns
  for (int s : owner_segment)
    if (s >= 0 && s < m.num_segments) ++owned[at(s)];
  for (int i = 0; i < m.samples.size(); ++i) {
    const int s = m.sample_segment[at(i)];
    if (s < 0 || s >= m.num_segments) continue;
    float sc = cr.score[at(i)];
    const int q = cr.best_match[at(i)];
    if (o.claim_power > 0 && q >= 0 && owner_segment[at(q)] != s && owner_score[at(q)] > 0)
      sc *= std::pow(sc / owner_score[at(q)], o.claim_power);
    sum[at(s)] += sc;
    cnt[at(s)]++;
  }
  std::vector<float> means(segs, -1.0f);
  for (std::size_t s = 0; s < segs; ++s) {
    const float share = m.segment_share[s];
    if (cnt[s] < 2 || share < o.min_segment_share) continue;
    float mean = static_cast<float>(sum[s] / cnt[s]);
    if (o.coverage_power > 0 && nq > 0) {
      const float ratio = static_cast<float>(owned[s]) / (share * static_cast<float>(nq));
      mean *= std::pow(std::min(1.0f, ratio), o.coverage_power);
    }
    means[s] = mean;
  }
  return means;
}

namespace {

// The local removal cue on the lowest-scored candidates below the relative threshold.
void apply_local_removal(std::vector<SegmentScore>& scored, const SuggestionModel& m, const CorrespondenceIndex& query,
                         const SuggestTuning& t) {
  const LocalRemovalOptions& lr = t.local_removal;
  if (lr.weight <= 0 || lr.candidates <= 0) return;
  std::vector<SegmentScore*> tested;
  for (SegmentScore& c : scored)
    if (c.relative < t.relative_threshold) tested.push_back(&c);
  std::sort(tested.begin(), tested.end(), [](const SegmentScore* a, const SegmentScore* b) { return a->score < b->score; });
  tested.resize(std::min(tested.size(), static_cast<std::size_t>(lr.candidates)));
  std::vector<int> segs;
  for (const SegmentScore* c : tested) segs.push_back(c->segment);
  const std::vector<float> g = local_removal_gains(m.samples, m.sample_segment, segs, query, t.local, lr);
  for (std::size_t k = 0; k < tested.size(); ++k) {
    tested[k]->local_gain = g[k];
    tested[k]->score *= std::exp(-lr.weight * g[k]);
  }
}

}  // namespace

ModelScoring score_model(const SuggestionLibrary& library, int mi, const QueryIndex& query,
                         const std::vector<float>& removal_gain, const SuggestTuning& t, const LocalSignatures& query_local) {
  const auto tm = std::chrono::steady_clock::now();
  ModelScoring w;
  const SuggestionModel& m = library.model(mi);
  if ((w.unusable = unusable_reason(library, mi, query_local)) == 0) {
    const CorrespondenceIndex& index = *query.index;
    const auto kept = std::find(query.voters.begin(), query.voters.end(), mi);
    const CorrespondenceResult cr = kept != query.voters.end() ? query.voter_matches[at(static_cast<int>(kept - query.voters.begin()))]
                                                               : index.match(*library.local(mi));
    const std::vector<float> means = segment_means(cr, index.query().size(), m, t);
    std::vector<float> gain = t.removal_weight > 0 ? removal_gain : std::vector<float>();
    gain.resize(means.size(), 0.0f);
    // The best-matched segment stands for "what the query has"; the threshold is on the means,
    // the order among those below it by the means with the removal factor.
    for (float mean : means) w.top = std::max(w.top, mean);
    for (int s = 0; s < m.num_segments; ++s) {
      const float mean = means[at(s)];
      if (mean < 0 || m.segment_share[at(s)] > t.max_segment_share) continue;
      w.scored.push_back({s, mean * std::exp(-t.removal_weight * gain[at(s)]), mean / w.top, 0});
    }
    apply_local_removal(w.scored, m, index, t);
    float highest = 0;
    for (const SegmentScore& c : w.scored) highest = std::max(highest, c.score);
    for (SegmentScore& c : w.scored) c.order = std::max(0.0f, std::log(highest + kTiny) - std::log(c.score + kTiny));
    std::sort(w.scored.begin(), w.scored.end(), [](const SegmentScore& a, const SegmentScore& b) { return a.score < b.score; });
  }
  w.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tm).count();
  return w;
}

void finish_candidates(ModelScoring& w, const SuggestionLibrary& library, int mi, const SuggestOptions& o) {
  const std::vector<Signature>& shapes = library.segment_shapes(mi);
  std::stable_sort(w.scored.begin(), w.scored.end(), [](const SegmentScore& a, const SegmentScore& b) { return a.order > b.order; });
  const std::size_t keep = static_cast<std::size_t>(std::max(0, o.max_per_model)) + 4;
  for (const SegmentScore& c : w.scored) {
    if (w.cands.size() >= keep) break;
    if (!(c.relative < o.tuning.relative_threshold)) continue;
    SegmentCandidate cand{c.score, c.relative, c.segment, shapes[at(c.segment)]};
    if (!cand.signature.empty()) w.cands.push_back(std::move(cand));
  }
  if (!w.cands.empty() && !(w.cands.front().relative < o.tuning.model_threshold)) {  // nothing clearly missing
    w.cands.clear();
    w.unclear = true;
  }
}

// ---- consensus ------------------------------------------------------------------------

void blend_by_consensus(std::vector<ModelScoring>& early, const std::vector<int>& walk, const SuggestionLibrary& library,
                        const ConsensusOptions& cons, int threads) {
  const std::size_t k = early.size();
  std::vector<std::pair<std::size_t, std::size_t>> pairs;  // unordered: (a, b) makes (b, a) too
  for (std::size_t a = 0; a < k; ++a)
    for (std::size_t b = a + 1; b < k; ++b)
      if (!early[a].unusable && !early[b].unusable) pairs.push_back({a, b});
  std::vector<std::shared_ptr<const SegmentAffinity>> affinity(k * k);
  tbb::task_arena arena(std::max(1, threads));
  arena.execute([&] {
    tbb::parallel_for(std::size_t{0}, pairs.size(), [&](std::size_t p) {
      const auto [a, b] = pairs[p];
      affinity[a * k + b] = library.affinity(walk[a], walk[b], cons.stride, cons.shape_power);
      affinity[b * k + a] = library.affinity(walk[b], walk[a], cons.stride, cons.shape_power);
    }, tbb::simple_partitioner());
  });
  std::vector<std::vector<float>> novelty(k);
  for (std::size_t i = 0; i < k; ++i) {
    novelty[i].assign(static_cast<std::size_t>(early[i].unusable ? 0 : library.model(walk[i]).num_segments), 0.0f);
    for (const SegmentScore& c : early[i].scored) novelty[i][at(c.segment)] = c.order;
  }
  const auto blended = consensus_novelty(novelty, [&](int a, int b) { return affinity[at(a) * k + at(b)].get(); }, cons);
  for (std::size_t i = 0; i < k; ++i)
    for (SegmentScore& c : early[i].scored) c.order = blended[i][at(c.segment)];
}

// ---- page -----------------------------------------------------------------------------

PageBuilder::PageBuilder(const SuggestionLibrary& library, const SuggestOptions& options, const std::vector<float>& similarity)
    : library_(library), options_(options), similarity_(similarity) {
  for (const auto* list : {&options.more_like, &options.fewer_like})
    for (const std::string& id : *list) {
      const auto [mi, seg] = parse_suggestion_id(id, library);
      (list == &options.more_like ? liked_ : disliked_).push_back(library.segment_shapes(mi)[at(seg)]);
    }
}

void PageBuilder::add(int mi, int position, ModelScoring& w, const SuggestionStream& stream) {
  const SuggestOptions& o = options_;
  const SuggestionModel& m = library_.model(mi);
  no_segments_ += w.unusable == 1;
  no_local_ += w.unusable == 2;
  SuggestModelReport report;
  report.model_index = mi;
  report.model_rank = position + 1;
  std::vector<Suggestion> fresh;
  for (SegmentCandidate& c : w.cands) {
    if (static_cast<int>(fresh.size()) >= o.max_per_model) break;
    // Duplicates of earlier suggestions (this model's or earlier models') are dropped; a model
    // whose most novel candidate is one gives nothing (skip_repeating_models).
    const Suggestion* repeated = nullptr;
    for (const auto* list : {&result_.suggestions, &fresh})
      for (const Suggestion& e : *list)
        if (!repeated && signature_similarity(c.signature, e.signature) >= o.tuning.duplicate_similarity) repeated = &e;
    if (repeated && o.tuning.skip_repeating_models && &c == &w.cands.front()) {
      report.repeats = repeated->id;
      break;
    }
    if (repeated || max_similarity(c.signature, disliked_) >= o.tuning.duplicate_similarity) continue;
    Suggestion sg;
    sg.signature = std::move(c.signature);
    sg.model_index = mi;
    sg.model_id = library_.index().models()[at(mi)].id;
    sg.segment = c.segment;
    sg.id = std::to_string(sg.model_id) + "." + std::to_string(c.segment);
    sg.score = c.score;
    sg.novelty = std::clamp(1.0f - c.relative, 0.0f, 1.0f);
    sg.retrieval_similarity = similarity_[at(mi)];
    sg.model_rank = report.model_rank;
    sg.share = m.segment_share[at(c.segment)];
    // Round robin: every model's most novel suggestion in walk order, then every model's
    // second, ...; positive, so the feedback factors move it the right way.
    float r = static_cast<float>(std::max(1, o.max_per_model) - static_cast<int>(fresh.size())) +
              0.5f / static_cast<float>(sg.model_rank);
    if (!liked_.empty()) r *= 1.0f + o.feedback_weight * max_similarity(sg.signature, liked_);
    if (!disliked_.empty()) r *= std::max(0.0f, 1.0f - o.feedback_weight * max_similarity(sg.signature, disliked_));
    sg.rank_score = r;
    for (int f = 0; f < static_cast<int>(m.face_segment.size()); ++f)
      if (m.face_segment[at(f)] == c.segment) sg.faces.push_back(f);
    fresh.push_back(std::move(sg));
  }
  report.suggestions = static_cast<int>(fresh.size());
  report.ms = w.ms;
  report.segment_scores = std::move(w.scored);
  report.top = w.top;
  report.unclear = w.unclear;
  if (stream) stream(report, fresh);
  if (!fresh.empty()) ++giving_;
  result_.models.push_back(report);
  for (auto& s : fresh) result_.suggestions.push_back(std::move(s));
}

SuggestResult PageBuilder::finish() {
  SuggestResult& r = result_;
  std::stable_sort(r.suggestions.begin(), r.suggestions.end(),
                   [](const Suggestion& a, const Suggestion& b) { return a.rank_score > b.rank_score; });
  for (std::size_t k = 0; k < r.suggestions.size(); ++k) r.suggestions[k].rank = static_cast<int>(k) + 1;
  const int examined = static_cast<int>(r.models.size());
  if (r.suggestions.empty() && r.models.empty())
    r.reason = "no library model to suggest from (the only models were left out)";
  else if (r.suggestions.empty() && no_segments_ == examined)
    r.reason = "the library's models have no segments yet (index the library again to segment them)";
  else if (r.suggestions.empty() && no_local_ + no_segments_ == examined)
    r.reason = "the library's local signatures are missing or were computed with other settings (index it again)";
  else if (r.suggestions.empty())
    r.reason = "no retrieved model has a segment that the query lacks (" + std::to_string(examined) + " models examined)";
  return std::move(r);
}

}  // namespace inspire
