#include "suggest/suggest.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <numeric>
#include <optional>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "core/error.h"
#include "library/removal_d3.h"
#include "suggest/query_scale.h"

namespace inspire {

namespace {

constexpr float kTiny = 1e-6f;  // keeps the logs of zero scores finite

struct Feedback {
  std::vector<Signature> liked, disliked;
};

float max_similarity(const Signature& s, const std::vector<Signature>& set) {
  float best = 0;
  for (const Signature& t : set)
    if (s.compatible(t)) best = std::max(best, signature_similarity(s, t));
  return best;
}


// What the page is sorted by (higher first) for a suggestion at 0-based `position` among its
// model's suggestions (SuggestOptions::rank_mode), with the feedback factors applied.
float rank_score_of(const Suggestion& sg, int position, const SuggestOptions& o, const Feedback& fb) {
  float r = 0;
  switch (o.rank_mode) {
    case 1:  // walk order first, then novelty within a model
      r = 1.0f / static_cast<float>(sg.model_rank) + 1e-3f * sg.novelty;
      break;
    case 2:  // novelty, discounted by walk position
      r = sg.novelty / (1.0f + 0.25f * static_cast<float>(sg.model_rank - 1));
      break;
    case 3:  // position within its model first, then walk order
      // (positive, so the feedback factors below move it the right way)
      r = static_cast<float>(std::max(1, o.max_per_model) - position) + 0.5f / static_cast<float>(sg.model_rank);
      break;
    default:
      r = sg.novelty * sg.retrieval_similarity;
  }
  if (!fb.liked.empty()) r *= 1.0f + o.feedback_weight * max_similarity(sg.signature, fb.liked);
  if (!fb.disliked.empty()) r *= std::max(0.0f, 1.0f - o.feedback_weight * max_similarity(sg.signature, fb.disliked));
  return r;
}

// Mean correspondence score of every segment of `m`, given its samples' best matches `cr`
// against a target of `nq` samples, with the claim and coverage adjustments
// (SuggestOptions::claim_power, coverage_power); -1 for a segment too small to judge (fewer
// than 2 samples, or a share of the model below min_segment_share).
std::vector<float> segment_means(const CorrespondenceResult& cr, int nq, const SuggestionModel& m, const SuggestOptions& o) {
  const auto segs = static_cast<std::size_t>(m.num_segments);
  std::vector<double> sum(segs, 0.0);
  std::vector<int> cnt(segs, 0);
  // Which segment owns each target sample: the one of the model sample matching it best.
  std::vector<float> owner_score;
  std::vector<int> owner_segment;
  if (o.claim_power > 0 || o.coverage_power > 0) {
    owner_score.assign(static_cast<std::size_t>(nq), 0.0f);
    owner_segment.assign(static_cast<std::size_t>(nq), -1);
    for (int i = 0; i < m.samples.size(); ++i) {
      const int q = cr.best_match[static_cast<std::size_t>(i)];
      const float sc = cr.score[static_cast<std::size_t>(i)];
      if (q >= 0 && sc > owner_score[static_cast<std::size_t>(q)]) {
        owner_score[static_cast<std::size_t>(q)] = sc;
        owner_segment[static_cast<std::size_t>(q)] = m.sample_segment[static_cast<std::size_t>(i)];
      }
    }
  }
  std::vector<int> owned(segs, 0);  // target samples each segment owns
  for (int s : owner_segment)
    if (s >= 0 && s < m.num_segments) ++owned[static_cast<std::size_t>(s)];
  for (int i = 0; i < m.samples.size(); ++i) {
    const int s = m.sample_segment[static_cast<std::size_t>(i)];
    if (s < 0 || s >= m.num_segments) continue;
    float sc = cr.score[static_cast<std::size_t>(i)];
    const int q = cr.best_match[static_cast<std::size_t>(i)];
    if (o.claim_power > 0 && q >= 0 && owner_segment[static_cast<std::size_t>(q)] != s && owner_score[static_cast<std::size_t>(q)] > 0)
      sc *= std::pow(sc / owner_score[static_cast<std::size_t>(q)], o.claim_power);
    sum[static_cast<std::size_t>(s)] += sc;
    cnt[static_cast<std::size_t>(s)]++;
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

}  // namespace

RemovalOptions removal_options(const SuggestOptions& o) {
  RemovalOptions r;
  r.stride = o.removal_stride;
  r.min_segment_share = o.min_segment_share;
  r.max_segment_share = o.max_segment_share;
  return r;
}

namespace {

// removal_gains from the query's removal D3 and the model's removal signatures (d3).
std::vector<float> gains_from(const Signature& query_d3, const std::vector<Signature>& removal) {
  std::vector<float> gain(removal.empty() ? 0 : removal.size() - 1, 0.0f);
  if (query_d3.empty() || removal.empty() || removal[0].empty() || !query_d3.compatible(removal[0])) return gain;
  const float base = signature_similarity(query_d3, removal[0]);
  for (std::size_t s = 0; s < gain.size(); ++s)
    if (!removal[s + 1].empty()) gain[s] = signature_similarity(query_d3, removal[s + 1]) - base;
  return gain;
}

}  // namespace

std::vector<float> removal_gains(const SampleSet& query, const SuggestionModel& model, const SuggestOptions& options,
                                 const Signature& query_d3) {
  const Signature q = query_d3.empty() ? removal_d3(query, options.removal_stride) : query_d3;
  std::vector<float> gain = gains_from(q, removal_signatures(model.samples, model.sample_segment, removal_options(options)).d3);
  gain.resize(static_cast<std::size_t>(std::max(0, model.num_segments)), 0.0f);
  return gain;
}

SuggestQuery prepare_query(ShapeAnalysis analysis, const SuggestOptions& options) {
  SuggestQuery q;
  q.local = compute_local_signatures(analysis.samples, options.local).signatures;
  q.analysis = std::move(analysis);
  return q;
}

std::pair<int, int> parse_suggestion_id(const std::string& id, const SuggestionLibrary& library) {
  const auto dot = id.find('.');
  char* end = nullptr;
  if (dot == std::string::npos || dot == 0 || dot + 1 >= id.size())
    throw InputError("suggestion id '" + id + "' is malformed (expected <model id>.<segment>, e.g. 12.3)");
  const long long model_id = std::strtoll(id.c_str(), &end, 10);
  if (end != id.c_str() + dot) throw InputError("suggestion id '" + id + "' is malformed (model id is not a number)");
  const long seg = std::strtol(id.c_str() + dot + 1, &end, 10);
  if (*end != '\0' || seg < 0) throw InputError("suggestion id '" + id + "' is malformed (segment is not a number)");
  for (int i = 0; i < library.size(); ++i) {
    if (library.index().models()[static_cast<std::size_t>(i)].id != model_id) continue;
    if (seg >= library.model(i).num_segments)
      throw InputError("suggestion id '" + id + "': model " + std::to_string(model_id) + " has no segment " + std::to_string(seg));
    return {i, static_cast<int>(seg)};
  }
  throw InputError("suggestion id '" + id + "' does not exist in this library (no model " + std::to_string(model_id) + ")");
}

SuggestResult suggest(const SuggestQuery& query, const SuggestionLibrary& library, const SuggestOptions& o,
                      const SuggestionStream& stream) {
  const auto t0 = std::chrono::steady_clock::now();
  SuggestResult result;
  Feedback fb;
  for (const auto* list : {&o.more_like, &o.fewer_like})
    for (const std::string& id : *list) {
      const auto [mi, seg] = parse_suggestion_id(id, library);
      (list == &o.more_like ? fb.liked : fb.disliked).push_back(library.segment_shapes(mi)[static_cast<std::size_t>(seg)]);
    }
  if (library.size() == 0) {
    result.reason = "the library has no models with segments and local signatures";
    return result;
  }
  if (query.local.empty()) {
    result.reason = "the query has no surface samples";
    return result;
  }

  // Retrieval (paper section 2): rank by D3, then diversify the head of the ranking by MMR.
  const LibraryIndex& index = library.index();
  const int threads = o.threads > 0 ? o.threads : tbb::this_task_arena::max_concurrency();
  tbb::task_arena arena(std::max(1, threads));
  std::vector<float> sim = index.scan(query.analysis.d3);
  std::vector<int> order;
  int excluded = -1;
  for (int i = 0; i < index.size(); ++i) {
    if (index.models()[static_cast<std::size_t>(i)].id != o.exclude_model) order.push_back(i);
    else excluded = i;
  }
  const std::vector<float> score = o.rerank ? index.rerank(sim, excluded) : sim;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return score[static_cast<std::size_t>(a)] > score[static_cast<std::size_t>(b)]; });
  const std::size_t scanned = std::min(order.size(), static_cast<std::size_t>(std::max(1, o.max_models_scanned)));
  const RemovalOptions ro = removal_options(o);
  const Signature query_d3 =
      o.removal_weight > 0 || o.partial_weight > 0 ? removal_d3(query.analysis.samples, ro.stride) : Signature();
  // Partial retrieval (SuggestOptions::partial_weight) ranks the whole library, so it needs the
  // removal gains of every model; the segment order only those of the scanned ones. Computed
  // once here for both.
  const bool partial = o.partial_weight > 0 && !o.rerank && !query_d3.empty();
  std::vector<std::vector<float>> removal_gain(static_cast<std::size_t>(index.size()));
  if (!query_d3.empty()) {
    arena.execute([&] {
      tbb::parallel_for(std::size_t{0}, partial ? order.size() : scanned, [&](std::size_t k) {
        const int mi = order[k];
        removal_gain[static_cast<std::size_t>(mi)] = gains_from(query_d3, library.removal(mi, ro)->d3);
      });
    });
  }
  if (partial) {
    // A model that looks more like the query once one of its segments is gone moves up by that
    // lift, from anywhere in the library.
    for (const int mi : order) {
      float lift = 0;
      for (float g : removal_gain[static_cast<std::size_t>(mi)]) lift = std::max(lift, g);
      sim[static_cast<std::size_t>(mi)] += o.partial_weight * lift;
    }
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return sim[static_cast<std::size_t>(a)] > sim[static_cast<std::size_t>(b)]; });
  }
  order.resize(scanned);
  // MMR reorders the head of the ranking (the `pool` best-ranked models); the rest follow in
  // ranking order. Relevance stays in similarity units: the k-th model of the (re-)ranked
  // order gets the k-th largest raw similarity (as LibraryIndex::search does).
  const std::size_t pool = std::min(order.size(), static_cast<std::size_t>(o.pool > 0 ? o.pool : o.max_models_scanned));
  std::vector<int> head(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(pool));
  std::vector<float> relevance;
  if (o.rerank) {
    for (int i = 0; i < index.size(); ++i)
      if (i != excluded) relevance.push_back(sim[static_cast<std::size_t>(i)]);
    std::partial_sort(relevance.begin(), relevance.begin() + static_cast<std::ptrdiff_t>(pool), relevance.end(), std::greater<float>());
    relevance.resize(pool);
  } else {
    for (int i : head) relevance.push_back(sim[static_cast<std::size_t>(i)]);
  }
  MmrOptions mmr;
  mmr.lambda = o.lambda;
  mmr.count = static_cast<int>(head.size());
  std::vector<int> walk = mmr_diversify(head, relevance, [&](int a, int b) {
    return signature_similarity(index.d3(a), index.d3(b));
  }, mmr);
  walk.insert(walk.end(), order.begin() + static_cast<std::ptrdiff_t>(pool), order.end());

  // Correspondence (paper section 3.2) and suggestions (section 3) per retrieved model. The
  // per-model work (correspondence, segment scores, candidate signatures) runs for a batch of
  // models at once on `threads` threads; duplicates, feedback and streaming then go through
  // the batch in walk order, so the result does not depend on the thread count.
  CorrespondenceIndexOptions co = o.correspondence;
  co.threads = 1;              // each model's match runs on one thread (models run in parallel)
  co.build_threads = threads;
  // Why a model cannot be used: 1 no segments, 2 local signatures missing or of other settings.
  auto unusable = [&](int mi) {
    const SuggestionModel& m = library.model(mi);
    if (m.num_segments == 0 || static_cast<int>(m.sample_segment.size()) != m.samples.size()) return 1;
    const LocalSignatures& l = library.local(mi);
    return l.size() != m.samples.size() || l.size() == 0 || !l.compatible(query.local) ? 2 : 0;
  };
  std::optional<CorrespondenceIndex> built;
  arena.execute([&] { built.emplace(query.local, co); });
  // The query's scale (SuggestOptions::query_scale): the first usable models of the walk are
  // matched and vote. When the estimate is below the trigger, the query's local signatures are
  // made again at that scale and placed in the index's subspaces (the index keeps them);
  // otherwise those matches are the models' own (kept in `voter_matches` for work_on).
  std::vector<int> voters;
  std::vector<CorrespondenceResult> voter_matches;
  if (o.query_scale.models > 0) {
    for (std::size_t k = 0; k < walk.size() && static_cast<int>(voters.size()) < o.query_scale.models; ++k)
      if (!unusable(walk[k])) voters.push_back(walk[k]);
    voter_matches.resize(voters.size());
    arena.execute([&] {
      tbb::parallel_for(std::size_t{0}, voters.size(), [&](std::size_t k) {
        voter_matches[k] = built->match(library.local(voters[k]));
      }, tbb::simple_partitioner());
    });
    std::vector<const MatX3f*> positions;
    for (const int mi : voters) positions.push_back(&library.model(mi).samples.P);
    const float scale = estimate_query_scale(query.analysis.samples.P, positions, voter_matches, o.query_scale);
    if (scale < o.query_scale.trigger) {
      result.query_scale = scale;
      voters.clear();
      voter_matches.clear();
      const SampleSet samples = rescale_samples(query.analysis.samples, scale, o.query_scale.scale_sdf);
      arena.execute([&] {
        // The first index's subspaces serve the rescaled signatures (same shape, nearly the same
        // features): all 1056 LPSB tests give the same figures as a fresh fit (0.719 / 0.854 /
        // 0.776 against 0.719 / 0.854 / 0.777), and Ant/81's page in a fresh server 1.04-1.08 s
        // instead of 1.18-1.19 s.
        *built = CorrespondenceIndex(compute_local_signatures(samples, o.local).signatures, *built);
      });
    }
  }
  const CorrespondenceIndex& correspondence = *built;
  struct Candidate {
    float score = 0;     // SegmentScore::score
    float relative = 0;  // SegmentScore::relative
    int segment = 0;
    Signature signature;
  };
  struct ModelWork {
    float top = 0;
    std::vector<Candidate> cands;  // eligible segments below the threshold, most novel first
    std::vector<SegmentScore> scored;  // every eligible segment (SuggestModelReport::segment_scores)
    double ms = 0;
    int unusable = 0;  // 1: no segments, 2: local signatures missing or of other settings
    bool unclear = false;  // candidates dropped by SuggestOptions::model_threshold
  };
  // Segment scores of one model (the correspondence, the part of the work that takes time).
  auto work_on = [&](int mi) {
    const auto tm = std::chrono::steady_clock::now();
    ModelWork w;
    const SuggestionModel& m = library.model(mi);
    if ((w.unusable = unusable(mi)) == 0) {
      const LocalSignatures* local = &library.local(mi);
      CorrespondenceResult cr;
      const auto kept = std::find(voters.begin(), voters.end(), mi);
      if (kept != voters.end()) cr = std::move(voter_matches[static_cast<std::size_t>(kept - voters.begin())]);  // worked on once
      else cr = correspondence.match(*local);  // one thread (options.threads is for the build)
      const std::vector<float> means = segment_means(cr, correspondence.query().size(), m, o);
      std::vector<float> gain = o.removal_weight > 0 ? removal_gain[static_cast<std::size_t>(mi)] : std::vector<float>();
      gain.resize(means.size(), 0.0f);
      // Eligible segments: the best-matched one stands for "what the query has" (see
      // SuggestOptions::relative_threshold); the threshold is on the means, the order among
      // those below it by the means with the removal factor.
      for (float mean : means) w.top = std::max(w.top, mean);
      for (int s = 0; s < m.num_segments; ++s) {
        const float mean = means[static_cast<std::size_t>(s)];
        if (mean < 0 || m.segment_share[static_cast<std::size_t>(s)] > o.max_segment_share) continue;
        w.scored.push_back({s, mean * std::exp(-o.removal_weight * gain[static_cast<std::size_t>(s)]), mean / w.top, 0});
      }
      // The local removal cue on the lowest-scored candidates (SuggestOptions::local_removal).
      const LocalRemovalOptions& lr = o.local_removal;
      if (lr.weight > 0 && lr.candidates > 0) {
        std::vector<SegmentScore*> tested;
        for (SegmentScore& c : w.scored)
          if (c.relative < o.relative_threshold) tested.push_back(&c);
        std::sort(tested.begin(), tested.end(), [](const SegmentScore* a, const SegmentScore* b) { return a->score < b->score; });
        tested.resize(std::min(tested.size(), static_cast<std::size_t>(lr.candidates)));
        std::vector<int> segs;
        for (const SegmentScore* c : tested) segs.push_back(c->segment);
        const std::vector<float> g = local_removal_gains(m.samples, m.sample_segment, segs, correspondence, o.local, lr);
        for (std::size_t k = 0; k < tested.size(); ++k) {
          tested[k]->local_gain = g[k];
          tested[k]->score *= std::exp(-lr.weight * g[k]);
        }
      }
      float highest = 0;
      for (const SegmentScore& c : w.scored) highest = std::max(highest, c.score);
      for (SegmentScore& c : w.scored) c.order = std::max(0.0f, std::log(highest + kTiny) - std::log(c.score + kTiny));
      std::sort(w.scored.begin(), w.scored.end(), [](const SegmentScore& a, const SegmentScore& b) { return a.score < b.score; });
    }
    w.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tm).count();
    return w;
  };
  // The candidates of a model in their final order, with the signatures of those that can make
  // the page (a few spare for duplicates).
  auto finish = [&](ModelWork& w, int mi) {
    const std::vector<Signature>& shapes = library.segment_shapes(mi);
    std::stable_sort(w.scored.begin(), w.scored.end(), [](const SegmentScore& a, const SegmentScore& b) { return a.order > b.order; });
    const std::size_t keep = static_cast<std::size_t>(std::max(0, o.max_per_model)) + 4;
    for (const SegmentScore& c : w.scored) {
      if (w.cands.size() >= keep) break;
      if (!(c.relative < o.relative_threshold)) continue;
      Candidate cand{c.score, c.relative, c.segment, shapes[static_cast<std::size_t>(c.segment)]};
      if (!cand.signature.empty()) w.cands.push_back(std::move(cand));
    }
    // No clearly missing part (SuggestOptions::model_threshold): the model gives nothing.
    if (!w.cands.empty() && !(w.cands.front().relative < o.model_threshold)) {
      w.cands.clear();
      w.unclear = true;
    }
  };
  // Cross-model consensus (suggest/consensus.h) over the first models of the walk: their
  // segment scores are made up front, and each segment's order is blended with its
  // counterparts' in the others.
  const ConsensusOptions& cons = o.consensus;
  const bool use_consensus = cons.weight > 0 && cons.models >= 2;
  std::vector<ModelWork> early(use_consensus ? std::min(walk.size(), static_cast<std::size_t>(cons.models)) : 0);
  if (!early.empty()) {
    const std::size_t k = early.size();
    arena.execute([&] {
      tbb::parallel_for(std::size_t{0}, k, [&](std::size_t i) { early[i] = work_on(walk[i]); }, tbb::simple_partitioner());
    });
    std::vector<std::pair<std::size_t, std::size_t>> pairs;  // unordered: (a, b) makes (b, a) too
    for (std::size_t a = 0; a < k; ++a)
      for (std::size_t b = a + 1; b < k; ++b)
        if (!early[a].unusable && !early[b].unusable) pairs.push_back({a, b});
    std::vector<std::shared_ptr<const SegmentAffinity>> affinity(k * k);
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
      for (const SegmentScore& c : early[i].scored) novelty[i][static_cast<std::size_t>(c.segment)] = c.order;
    }
    // The kept pairs come weighted by how alike the two segments' shapes are
    // (ConsensusOptions::shape_power).
    const auto blended = consensus_novelty(novelty, [&](int a, int b) {
      return affinity[static_cast<std::size_t>(a) * k + static_cast<std::size_t>(b)].get();
    }, cons);
    for (std::size_t i = 0; i < k; ++i)
      for (SegmentScore& c : early[i].scored) c.order = blended[i][static_cast<std::size_t>(c.segment)];
  }
  int giving = 0, no_segments = 0, no_local = 0;
  for (std::size_t r0 = 0; r0 < walk.size() && giving < o.models;) {
    // Enough models for the suggestions still missing, at least one per thread.
    const std::size_t batch = std::min(walk.size() - r0, static_cast<std::size_t>(std::max(threads, 1)));
    std::vector<ModelWork> works(batch);
    arena.execute([&] {
      tbb::parallel_for(std::size_t{0}, batch, [&](std::size_t b) {
        const std::size_t r = r0 + b;
        works[b] = r < early.size() ? std::move(early[r]) : work_on(walk[r]);
        finish(works[b], walk[r]);
      }, tbb::simple_partitioner());
    });
    for (std::size_t b = 0; b < batch && giving < o.models; ++b) {
      const std::size_t r = r0 + b;
      const int mi = walk[r];
      const SuggestionModel& m = library.model(mi);
      ModelWork& w = works[b];
      no_segments += w.unusable == 1;
      no_local += w.unusable == 2;
      SuggestModelReport report;
      report.model_index = mi;
      report.model_rank = static_cast<int>(r) + 1;
      std::vector<Suggestion> fresh;
      for (Candidate& c : w.cands) {
        if (static_cast<int>(fresh.size()) >= o.max_per_model) break;
        // Duplicates of earlier suggestions (this model's or earlier models') are dropped; a
        // model whose most novel candidate is one gives nothing (skip_repeating_models).
        const Suggestion* repeated = nullptr;
        for (const auto* list : {&result.suggestions, &fresh})
          for (const Suggestion& e : *list)
            if (!repeated && signature_similarity(c.signature, e.signature) >= o.duplicate_similarity) repeated = &e;
        if (repeated && o.skip_repeating_models && &c == &w.cands.front()) {
          report.repeats = repeated->id;
          break;
        }
        if (repeated || max_similarity(c.signature, fb.disliked) >= o.duplicate_similarity) continue;
        Suggestion sg;
        sg.signature = std::move(c.signature);
        sg.model_index = mi;
        sg.model_id = index.models()[static_cast<std::size_t>(mi)].id;
        sg.segment = c.segment;
        sg.id = std::to_string(sg.model_id) + "." + std::to_string(c.segment);
        sg.score = c.score;
        sg.novelty = std::clamp(1.0f - c.relative, 0.0f, 1.0f);
        sg.retrieval_similarity = sim[static_cast<std::size_t>(mi)];
        sg.model_rank = report.model_rank;
        sg.share = m.segment_share[static_cast<std::size_t>(c.segment)];
        sg.rank_score = rank_score_of(sg, static_cast<int>(fresh.size()), o, fb);
        for (int f = 0; f < static_cast<int>(m.face_segment.size()); ++f)
          if (m.face_segment[static_cast<std::size_t>(f)] == c.segment) sg.faces.push_back(f);
        fresh.push_back(std::move(sg));
      }
      report.suggestions = static_cast<int>(fresh.size());
      report.ms = w.ms;
      report.segment_scores = std::move(w.scored);
      report.top = w.top;
      report.unclear = w.unclear;
      if (stream) stream(report, fresh);
      if (!fresh.empty()) ++giving;
      result.models.push_back(report);
      for (auto& s : fresh) result.suggestions.push_back(std::move(s));
    }
    r0 += batch;
  }
  std::stable_sort(result.suggestions.begin(), result.suggestions.end(),
                   [](const Suggestion& a, const Suggestion& b) { return a.rank_score > b.rank_score; });
  for (std::size_t k = 0; k < result.suggestions.size(); ++k) result.suggestions[k].rank = static_cast<int>(k) + 1;
  if (result.suggestions.empty() && result.models.empty())
    result.reason = "no library model to suggest from (the only models were left out)";
  else if (result.suggestions.empty() && no_segments == static_cast<int>(result.models.size()))
    result.reason = "the library's models have no segments yet (index the library again to segment them)";
  else if (result.suggestions.empty() && no_local + no_segments == static_cast<int>(result.models.size()))
    result.reason = "the library's local signatures are missing or were computed with other settings (index it again)";
  else if (result.suggestions.empty())
    result.reason = "no retrieved model has a segment that the query lacks (" + std::to_string(result.models.size()) +
                    " models examined)";
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace inspire
