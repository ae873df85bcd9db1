#include "suggest/suggest.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "core/error.h"
#include "library/removal_d3.h"
#include "suggest/suggest_stages.h"

namespace inspire {

RemovalOptions removal_options(const SuggestTuning& o) {
  RemovalOptions r;
  r.stride = o.removal_stride;
  r.min_segment_share = o.min_segment_share;
  r.max_segment_share = o.max_segment_share;
  return r;
}

std::vector<float> removal_gains(const SampleSet& query, const SuggestionModel& model, const SuggestTuning& tuning,
                                 const Signature& query_d3) {
  const Signature q = query_d3.empty() ? removal_d3(query, tuning.removal_stride) : query_d3;
  std::vector<float> gain = gains_from(q, removal_signatures(model.samples, model.sample_segment, removal_options(tuning)).d3);
  gain.resize(static_cast<std::size_t>(std::max(0, model.num_segments)), 0.0f);
  return gain;
}

SuggestQuery prepare_query(ShapeAnalysis analysis, const SuggestOptions& options) {
  SuggestQuery q;
  q.local = compute_local_signatures(analysis.samples, options.tuning.local).signatures;
  q.analysis = std::move(analysis);
  return q;
}

void add_tunables(Tunables& t, SuggestOptions& o) {
  t.add("lambda", &o.lambda, "MMR diversity of the retrieval list (1: by relevance only)");
  t.add("max_per_model", &o.max_per_model, "at most this many suggestions from one model");
  add_tunables(t, o.tuning);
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

// The paper's steps as stages (suggest/suggest_stages.h): retrieve, index the query, then
// score the walk's models a batch at a time (one model per thread) and page them in walk order,
// so the result does not depend on the thread count; the first consensus.models models are
// scored up front and blended by consensus.
SuggestResult suggest(const SuggestQuery& query, const SuggestionLibrary& library, const SuggestOptions& o,
                      const SuggestionStream& stream) {
  const auto t0 = std::chrono::steady_clock::now();
  const int threads = std::max(1, o.threads > 0 ? o.threads : tbb::this_task_arena::max_concurrency());
  const std::vector<float> none;
  SuggestResult empty;
  if (library.size() == 0 || query.local.empty()) {
    PageBuilder check(library, o, none);  // unknown feedback ids are still an error
    empty.reason = library.size() == 0 ? "the library has no models with segments and local signatures"
                                       : "the query has no surface samples";
    return empty;
  }
  const RetrievalWalk walk = retrieve_walk(query, library, o, threads);
  const QueryIndex index = index_query(query, library, walk.walk, o.tuning, threads);
  PageBuilder page(library, o, walk.similarity);
  tbb::task_arena arena(threads);
  // Scores walk positions [from, from + out.size()) into `out`, but those before `scored`
  // (already scored by the consensus), and finishes their candidates when told.
  auto score_range = [&](std::size_t from, std::vector<ModelScoring>& out, std::size_t scored, bool finish) {
    arena.execute([&] {
      tbb::parallel_for(std::size_t{0}, out.size(), [&](std::size_t b) {
        const int mi = walk.walk[from + b];
        if (from + b >= scored)
          out[b] = score_model(library, mi, index, walk.removal_gain[static_cast<std::size_t>(mi)], o.tuning, query.local);
        if (finish) finish_candidates(out[b], library, mi, o);
      }, tbb::simple_partitioner());
    });
  };
  const ConsensusOptions& cons = o.tuning.consensus;
  std::vector<ModelScoring> early;
  if (cons.weight > 0 && cons.models >= 2) {
    early.resize(std::min(walk.walk.size(), static_cast<std::size_t>(cons.models)));
    score_range(0, early, 0, false);
    blend_by_consensus(early, walk.walk, library, cons, threads);
  }
  for (std::size_t r0 = 0; r0 < walk.walk.size() && page.giving() < o.models;) {
    const std::size_t batch = std::min(walk.walk.size() - r0, static_cast<std::size_t>(threads));
    std::vector<ModelScoring> works(batch);
    for (std::size_t b = 0; b < batch; ++b)
      if (r0 + b < early.size()) works[b] = std::move(early[r0 + b]);
    score_range(r0, works, early.size(), true);
    for (std::size_t b = 0; b < batch && page.giving() < o.models; ++b)
      page.add(walk.walk[r0 + b], static_cast<int>(r0 + b), works[b], stream);
    r0 += batch;
  }
  SuggestResult result = page.finish();
  result.query_scale = index.scale;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace inspire
