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
#include "library/indexer.h"
#include "library/library_index.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

struct Analyzed {
  std::vector<ModelRecord> records;
  std::vector<Signature> d3, d2;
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
  const LibraryIndex index = LibraryIndex::from_signatures(lib.records, lib.d3, lib.d2);
  res.graph_build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tg).count();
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

  RetrievalScores t3, t2, t3raw;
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
    // 0: D3 as searched (re-ranked unless disabled), 1: D2, 2: raw D3 (only when re-ranked).
    for (int which = 0; which < (o.rerank ? 3 : 2); ++which) {
      const auto t0 = std::chrono::steady_clock::now();
      const std::vector<float> sim = index.ranking_scores(which == 1 ? queries.d2[qi] : queries.d3[qi], which == 1,
                                                          which == 0 && o.rerank, loo ? static_cast<int>(qi) : -1);
      if (which == 0) scan_ms_total += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      std::vector<int> order;
      for (int i = 0; i < index.size(); ++i)
        if (!(loo && static_cast<std::size_t>(i) == qi)) order.push_back(i);
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return sim[static_cast<std::size_t>(a)] > sim[static_cast<std::size_t>(b)]; });
      std::vector<std::string> ranked;
      ranked.reserve(order.size());
      for (int i : order) ranked.push_back(index.models()[static_cast<std::size_t>(i)].class_name);
      const RetrievalScores s = score_ranking(ranked, cls, relevant);
      if (which == 0) {
        accumulate(t3, s);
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
      } else if (which == 1) {
        accumulate(t2, s);
        add_curve(pr2_sum, pr2_n, interpolated_precision(ranked, cls, relevant));
      } else {
        accumulate(t3raw, s);
      }
    }
  }
  for (double& v : pr3_sum) v /= std::max(1, pr3_n);
  for (double& v : pr2_sum) v /= std::max(1, pr2_n);
  res.pr_d3 = pr3_sum;
  res.pr_d2 = pr2_sum;
  res.d3 = finish_mean(t3);
  res.d2 = finish_mean(t2);
  res.d3_raw = o.rerank ? finish_mean(t3raw) : res.d3;
  res.scan_ms = picks.empty() ? 0 : scan_ms_total / static_cast<double>(picks.size());
  res.per_class = nlohmann::json::object();
  for (const auto& [cls, s] : per_class) {
    const RetrievalScores m = finish_mean(s);
    res.per_class[cls] = {{"nn", m.nn}, {"ft", m.ft}, {"st", m.st}, {"dcg", m.dcg}, {"count", m.count}};
  }

  // One D3 compare, single core: many compares of stored pairs.
  if (index.size() >= 2) {
    const int reps = 20000;
    volatile float sink = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < reps; ++k) sink = sink + signature_similarity(index.d3(k % index.size()), index.d3((k * 7 + 1) % index.size()));
    res.compare_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / reps;
  }
  return res;
}

nlohmann::json to_json(const RetrievalEvalResult& r) {
  std::vector<double> recall_levels;
  for (std::size_t k = 0; k < r.pr_d3.size(); ++k) recall_levels.push_back(static_cast<double>(k) / static_cast<double>(r.pr_d3.size() - 1));
  nlohmann::json j = {{"nn", r.d3.nn},
                      {"ft", r.d3.ft},
                      {"st", r.d3.st},
                      {"dcg", r.d3.dcg},
                      {"d2", {{"nn", r.d2.nn}, {"ft", r.d2.ft}, {"st", r.d2.st}, {"dcg", r.d2.dcg}}},
                      {"d3_raw", {{"nn", r.d3_raw.nn}, {"ft", r.d3_raw.ft}, {"st", r.d3_raw.st}, {"dcg", r.d3_raw.dcg}}},
                      {"reranked", r.reranked},
                      {"graph_build_ms", r.graph_build_ms},
                      {"count", r.d3.count},
                      {"library_models", r.library_models},
                      {"failed", r.failed},
                      {"compare_us", r.compare_us},
                      {"scan_ms", r.scan_ms},
                      {"index_s_per_model", r.index_s_per_model},
                      {"per_class", r.per_class},
                      {"precision_recall", {{"recall", recall_levels}, {"d3", r.pr_d3}, {"d2", r.pr_d2}}},
                      {"examples", r.examples}};
  return j;
}

}  // namespace inspire
