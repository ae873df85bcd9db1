#include "eval/retrieval_eval.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <map>
#include <numeric>
#include <thread>

#include "core/error.h"
#include "eval/model_id.h"
#include "library/indexer.h"
#include "library/library_index.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

struct Analyzed {
  std::vector<ModelRecord> records;
  std::vector<Signature> d3, d2;
  std::vector<Panorama> panorama;
  std::vector<std::int64_t> model_id;  // eval/model_id.h, for the halves
  std::vector<double> seconds;
  int failed = 0;
};

Analyzed analyze_folder(const fs::path& dir, const RetrievalEvalOptions& o, const ProgressFn& progress,
                        std::atomic<std::size_t>& done, std::size_t total_hint) {
  const std::vector<fs::path> files = collect_mesh_files({dir});
  if (files.empty()) throw InputError(dir.string() + ": no mesh files found");
  std::vector<std::optional<ShapeAnalysis>> out(files.size());
  AnalyzeOptions a = o.analyze;
  a.parallel = false;
  std::atomic<int> failed{0};
  tbb::parallel_for(std::size_t{0}, files.size(), [&](std::size_t i) {
    try {
      ShapeAnalysis s = analyze_file(files[i], a);
      s.mesh = Mesh();  // keep only what retrieval needs
      s.samples = SampleSet();
      out[i] = std::move(s);
    } catch (const std::exception&) {
      ++failed;
    }
    if (progress) progress(++done, total_hint);
  });
  Analyzed r;
  r.failed = failed;
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (!out[i]) continue;
    ModelRecord rec;
    rec.id = static_cast<std::int64_t>(r.records.size()) + 1;
    rec.path = files[i].string();
    rec.class_name = files[i].parent_path().filename().string();
    r.records.push_back(rec);
    r.d3.push_back(std::move(out[i]->d3));
    r.d2.push_back(std::move(out[i]->d2));
    r.panorama.push_back(std::move(out[i]->panorama));
    r.model_id.push_back(model_id_of(files[i]));
    r.seconds.push_back(out[i]->cpu_seconds);
  }
  return r;
}

}  // namespace

RetrievalEvalResult evaluate_retrieval(const fs::path& library_dir, const std::optional<fs::path>& query_dir,
                                       const RetrievalEvalOptions& o, const ProgressFn& progress) {
  for (const auto& d : {std::optional<fs::path>(library_dir), query_dir})
    if (d && !fs::is_directory(*d)) throw InputError(d->string() + ": not a folder");
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));

  std::size_t total = collect_mesh_files({library_dir}).size();
  if (query_dir) total += collect_mesh_files({*query_dir}).size();
  std::atomic<std::size_t> done{0};
  Analyzed lib = analyze_folder(library_dir, o, progress, done, total);
  Analyzed qry = query_dir ? analyze_folder(*query_dir, o, progress, done, total) : Analyzed{};
  const bool loo = !query_dir;
  const Analyzed& queries = loo ? lib : qry;

  RetrievalEvalResult res;
  res.library_models = static_cast<int>(lib.records.size());
  res.failed = lib.failed + qry.failed;
  std::vector<double> secs = lib.seconds;
  secs.insert(secs.end(), qry.seconds.begin(), qry.seconds.end());
  res.index_s_per_model = secs.empty() ? 0 : std::accumulate(secs.begin(), secs.end(), 0.0) / static_cast<double>(secs.size());

  const auto tg = std::chrono::steady_clock::now();
  const LibraryIndex index = LibraryIndex::from_signatures(lib.records, lib.d3, lib.d2, lib.panorama, o.rerank_options);
  res.graph_build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tg).count();
  // D3 alone with its own graph: the library's ranking before the panorama.
  const std::optional<LibraryIndex> d3_index =
      o.rerank ? std::optional<LibraryIndex>(LibraryIndex::from_signatures(lib.records, lib.d3, lib.d2, o.rerank_options)) : std::nullopt;
  const bool has_panorama = index.global_index().panorama_bytes() > 0;
  res.reranked = o.rerank;
  std::map<std::string, int> class_size;
  for (const auto& r : lib.records) class_size[r.class_name]++;

  std::vector<std::size_t> picks(queries.records.size());
  std::iota(picks.begin(), picks.end(), 0);
  if (o.max_queries > 0 && static_cast<std::size_t>(o.max_queries) < picks.size()) {
    std::vector<std::size_t> sub;
    const double step = static_cast<double>(picks.size()) / o.max_queries;
    for (int k = 0; k < o.max_queries; ++k) sub.push_back(static_cast<std::size_t>(k * step));
    picks = sub;
  }

  // The rankings scored for every query, in this order; the first is the one searched.
  enum Ranking { kSearched, kFusedRaw, kD3, kD3Raw, kD2, kPanorama, kRankings };
  RetrievalFigures* figures[kRankings] = {&res.searched, &res.fused_raw, &res.d3, &res.d3_raw, &res.d2, &res.panorama};
  std::vector<RetrievalFigures> totals(kRankings);
  std::map<std::string, RetrievalScores> per_class;
  std::vector<double> pr3_sum, pr2_sum;
  int pr3_n = 0, pr2_n = 0, hits_kept = 0, misses_kept = 0;
  auto add_curve = [](std::vector<double>& sum, int& n, const std::vector<double>& c) {
    if (c.empty()) return;
    if (sum.empty()) sum.assign(c.size(), 0.0);
    for (std::size_t k = 0; k < c.size(); ++k) sum[k] += c[k];
    ++n;
  };
  double scan_ms_total = 0;
  for (std::size_t qi : picks) {
    const std::string& cls = queries.records[qi].class_name;
    const int relevant = class_size[cls] - (loo ? 1 : 0);
    const int exclude = loo ? static_cast<int>(qi) : -1;
    const Signature& q3 = queries.d3[qi];
    const Signature& q2 = queries.d2[qi];
    const Panorama& qp = queries.panorama[qi];
    for (int which = 0; which < kRankings; ++which) {
      if (which == kPanorama && !has_panorama) continue;
      const auto t0 = std::chrono::steady_clock::now();
      std::vector<float> sim;
      switch (which) {
        case kSearched: sim = index.ranking_scores(q3, q2, qp, false, o.rerank, exclude); break;
        case kFusedRaw: sim = index.similarity(q3, qp); break;
        case kD3: sim = d3_index ? d3_index->ranking_scores(q3, false, true, exclude) : index.scan(q3); break;
        case kD3Raw: sim = index.scan(q3); break;
        case kD2: sim = index.scan(q2, true); break;
        case kPanorama: sim = index.global_index().scan_panorama(qp); break;
      }
      if (which == kSearched) scan_ms_total += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      std::vector<int> order;
      for (int i = 0; i < index.size(); ++i)
        if (!(loo && static_cast<std::size_t>(i) == qi)) order.push_back(i);
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return sim[static_cast<std::size_t>(a)] > sim[static_cast<std::size_t>(b)]; });
      std::vector<std::string> ranked;
      ranked.reserve(order.size());
      for (int i : order) ranked.push_back(index.models()[static_cast<std::size_t>(i)].class_name);
      const RetrievalScores s = score_ranking(ranked, cls, relevant);
      RetrievalFigures& t = totals[static_cast<std::size_t>(which)];
      accumulate(t.all, s);
      accumulate(queries.model_id[qi] % 2 == 0 ? t.even : t.odd, s);
      if (which == kSearched) {
        accumulate(per_class[cls], s);
        add_curve(pr3_sum, pr3_n, interpolated_precision(ranked, cls, relevant));
        const bool hit = !ranked.empty() && ranked[0] == cls;
        int& kept = hit ? hits_kept : misses_kept;
        if (s.count > 0 && kept < RetrievalEvalResult::kExamples) {
          ++kept;
          nlohmann::json top = nlohmann::json::array();
          for (std::size_t k = 0; k < order.size() && k < 5; ++k) {
            const auto& m = index.models()[static_cast<std::size_t>(order[k])];
            top.push_back({{"path", m.path}, {"class", m.class_name}});
          }
          res.examples.push_back({{"query", queries.records[qi].path}, {"class", cls}, {"hit", hit}, {"top", top}});
        }
      } else if (which == kD2) {
        add_curve(pr2_sum, pr2_n, interpolated_precision(ranked, cls, relevant));
      }
    }
  }
  for (int k = 0; k < kRankings; ++k) {
    const RetrievalFigures& t = totals[static_cast<std::size_t>(k)];
    *figures[k] = {finish_mean(t.all), finish_mean(t.even), finish_mean(t.odd)};
  }
  for (double& v : pr3_sum) v /= std::max(1, pr3_n);
  for (double& v : pr2_sum) v /= std::max(1, pr2_n);
  res.pr_d3 = pr3_sum;
  res.pr_d2 = pr2_sum;
  res.scan_ms = picks.empty() ? 0 : scan_ms_total / static_cast<double>(picks.size());
  res.per_class = nlohmann::json::object();
  for (const auto& [cls, s] : per_class) {
    const RetrievalScores m = finish_mean(s);
    res.per_class[cls] = {{"nn", m.nn}, {"ft", m.ft}, {"st", m.st}, {"dcg", m.dcg}, {"count", m.count}};
  }

  // Bytes per model: as stored (blob sizes) and as held by the scan indices.
  const double n = std::max(1, index.size());
  double d3_bytes = 0, d2_bytes = 0, panorama_bytes = 0;
  for (int i = 0; i < index.size(); ++i) {
    d3_bytes += static_cast<double>(index.d3(i).to_bytes().size());
    d2_bytes += static_cast<double>(index.d2(i).to_bytes().size());
    if (!index.panorama(i).empty()) panorama_bytes += static_cast<double>(index.panorama(i).to_bytes().size());
  }
  res.bytes_per_model = {{"d3", d3_bytes / n}, {"d2", d2_bytes / n}, {"panorama", panorama_bytes / n}};
  const GlobalIndex& g = index.global_index();
  res.memory_per_model = {{"d3", static_cast<double>(g.d3_bytes()) / n},
                          {"d2", static_cast<double>(g.d2_bytes()) / n},
                          {"panorama", static_cast<double>(g.panorama_bytes()) / n}};

  // One compare of each kind, single core: many compares of stored pairs.
  if (index.size() >= 2) {
    const int reps = 20000;
    volatile float sink = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < reps; ++k) sink = sink + signature_similarity(index.d3(k % index.size()), index.d3((k * 7 + 1) % index.size()));
    res.compare_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / reps;
    if (has_panorama) {
      const auto t1 = std::chrono::steady_clock::now();
      for (int k = 0; k < reps; ++k)
        sink = sink + panorama_distance(index.panorama(k % index.size()), index.panorama((k * 7 + 1) % index.size()));
      res.panorama_compare_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t1).count() / reps;
    }
  }
  return res;
}

namespace {

nlohmann::json scores_json(const RetrievalScores& s) { return {{"nn", s.nn}, {"ft", s.ft}, {"st", s.st}, {"dcg", s.dcg}}; }

nlohmann::json figures_json(const RetrievalFigures& f) {
  nlohmann::json j = scores_json(f.all);
  j["even"] = scores_json(f.even);
  j["odd"] = scores_json(f.odd);
  return j;
}

}  // namespace

nlohmann::json to_json(const RetrievalEvalResult& r) {
  std::vector<double> recall_levels;
  for (std::size_t k = 0; k < r.pr_d3.size(); ++k) recall_levels.push_back(static_cast<double>(k) / static_cast<double>(r.pr_d3.size() - 1));
  nlohmann::json j = {{"nn", r.searched.all.nn},
                      {"ft", r.searched.all.ft},
                      {"st", r.searched.all.st},
                      {"dcg", r.searched.all.dcg},
                      {"halves", {{"rule", "model id parity (eval/model_id.h)"},
                                  {"even", scores_json(r.searched.even)},
                                  {"odd", scores_json(r.searched.odd)}}},
                      {"d2", figures_json(r.d2)},
                      {"d3_raw", figures_json(r.d3_raw)},
                      {"descriptors", {{"d3", figures_json(r.d3)},
                                       {"d3_raw", figures_json(r.d3_raw)},
                                       {"d2", figures_json(r.d2)},
                                       {"panorama", figures_json(r.panorama)},
                                       {"fused_raw", figures_json(r.fused_raw)}}},
                      {"reranked", r.reranked},
                      {"graph_build_ms", r.graph_build_ms},
                      {"count", r.searched.all.count},
                      {"library_models", r.library_models},
                      {"failed", r.failed},
                      {"compare_us", r.compare_us},
                      {"panorama_compare_us", r.panorama_compare_us},
                      {"scan_ms", r.scan_ms},
                      {"index_s_per_model", r.index_s_per_model},
                      {"bytes_per_model", r.bytes_per_model},
                      {"memory_per_model", r.memory_per_model},
                      {"per_class", r.per_class},
                      {"precision_recall", {{"recall", recall_levels}, {"d3", r.pr_d3}, {"d2", r.pr_d2}}},
                      {"examples", r.examples}};
  return j;
}

}  // namespace inspire
