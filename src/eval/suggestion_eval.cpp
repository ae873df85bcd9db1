#include "eval/suggestion_eval.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <thread>

#include "core/error.h"
#include "eval/labeled_model.h"
#include "io/load_mesh.h"
#include "library/indexer.h"
#include "sampling/sample_surface.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

struct Model {
  fs::path path;
  std::string cls;
  Mesh mesh;               // original coordinates (queries are cut from it)
  FaceLabels labels;
  std::vector<float> area;  // per face
};

struct Test {
  int model;
  int label;
};

}  // namespace

SuggestionEvalResult evaluate_suggestions(const fs::path& dir, const SuggestionEvalOptions& o, const ProgressFn& progress) {
  if (!fs::is_directory(dir)) throw InputError(dir.string() + ": not a folder");
  std::vector<fs::path> files;
  for (const fs::path& f : collect_mesh_files({dir}))
    if (fs::exists(labels_path_for(f))) files.push_back(f);
  if (files.empty()) throw InputError(dir.string() + ": no meshes with <id>_labels.txt found");
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));

  // 1. The library: every model analyzed with segmentation and local signatures.
  AnalyzeOptions ao = o.analyze;
  ao.library_stages = true;
  ao.parallel = false;
  std::vector<std::optional<Model>> models(files.size());
  std::vector<std::optional<ShapeAnalysis>> analyses(files.size());
  std::atomic<std::size_t> done{0};
  tbb::parallel_for(std::size_t{0}, files.size(), [&](std::size_t i) {
    try {
      Model m;
      m.path = files[i];
      m.cls = files[i].parent_path().filename().string();
      m.mesh = load_mesh(files[i]).mesh;
      m.labels = read_face_labels(labels_path_for(files[i]), m.mesh.num_faces());
      m.area = face_areas(m.mesh);
      ShapeAnalysis a = analyze_mesh(m.mesh, ao);
      a.mesh = Mesh();
      analyses[i] = std::move(a);
      models[i] = std::move(m);
    } catch (const std::exception&) {
    }
    if (progress) progress(++done, files.size());
  });
  std::vector<Model> lib_models;
  std::vector<ModelRecord> records;
  std::vector<Signature> d3, d2;
  std::vector<SuggestionModel> sms;
  double secs = 0;
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (!models[i] || !analyses[i]) continue;
    ShapeAnalysis& a = *analyses[i];
    ModelRecord rec;
    rec.id = static_cast<std::int64_t>(records.size()) + 1;
    rec.path = files[i].string();
    rec.class_name = models[i]->cls;
    rec.faces = models[i]->mesh.num_faces();
    records.push_back(rec);
    d3.push_back(a.d3);
    d2.push_back(a.d2);
    SuggestionModel sm;
    sm.samples = std::move(a.samples);
    sm.local = std::move(a.local);
    sm.face_segment = a.segments.face_segment;
    sm.sample_segment = a.segments.sample_segment;
    finish_segment_stats(sm);
    sms.push_back(std::move(sm));
    secs += a.seconds;
    lib_models.push_back(std::move(*models[i]));
  }
  SuggestionEvalResult res;
  res.library_models = static_cast<int>(lib_models.size());
  res.index_s_per_model = lib_models.empty() ? 0 : secs / static_cast<double>(lib_models.size());
  const SuggestionLibrary library(LibraryIndex::from_signatures(records, d3, d2), std::move(sms));

  // 2. The tests: (model, label) with the label covering 2%-50% of the model's area.
  std::vector<Test> tests;
  for (int mi = 0; mi < static_cast<int>(lib_models.size()); ++mi) {
    const Model& m = lib_models[static_cast<std::size_t>(mi)];
    std::vector<double> share(m.labels.names.size(), 0.0);
    double total = 0;
    for (int f = 0; f < m.mesh.num_faces(); ++f) {
      share[static_cast<std::size_t>(m.labels.face_label[static_cast<std::size_t>(f)])] += m.area[static_cast<std::size_t>(f)];
      total += m.area[static_cast<std::size_t>(f)];
    }
    for (std::size_t l = 0; l < share.size(); ++l)
      if (total > 0 && share[l] / total >= o.min_label_share && share[l] / total <= o.max_label_share)
        tests.push_back({mi, static_cast<int>(l)});
  }
  if (o.max_queries > 0 && static_cast<std::size_t>(o.max_queries) < tests.size()) {
    std::vector<Test> sub;
    const double step = static_cast<double>(tests.size()) / o.max_queries;
    for (int k = 0; k < o.max_queries; ++k) sub.push_back(tests[static_cast<std::size_t>(k * step)]);
    tests = sub;
  }

  // 3. Run them. The label of a suggestion is its model's ground-truth label covering most of it.
  auto label_of = [&](const Suggestion& s, double* purity) {
    const Model& p = lib_models[static_cast<std::size_t>(s.model_index)];
    std::vector<double> a(p.labels.names.size(), 0.0);
    double total = 0;
    for (int f : s.faces) {
      a[static_cast<std::size_t>(p.labels.face_label[static_cast<std::size_t>(f)])] += p.area[static_cast<std::size_t>(f)];
      total += p.area[static_cast<std::size_t>(f)];
    }
    const auto best = std::max_element(a.begin(), a.end()) - a.begin();
    *purity = total > 0 ? a[static_cast<std::size_t>(best)] / total : 0;
    return p.labels.names[static_cast<std::size_t>(best)];
  };
  double h4 = 0, h12 = 0, nov = 0, pur = 0, nsug = 0;
  long long nov_n = 0, pur_n = 0;
  std::vector<double> times;
  std::map<std::string, std::array<double, 3>> per_class;
  AnalyzeOptions qo = o.analyze;
  qo.library_stages = false;
  qo.parallel = true;
  for (std::size_t t = 0; t < tests.size(); ++t) {
    const Model& m = lib_models[static_cast<std::size_t>(tests[t].model)];
    const std::string& cut_label = m.labels.names[static_cast<std::size_t>(tests[t].label)];
    std::vector<int> keep;
    std::set<std::string> remaining;
    for (int f = 0; f < m.mesh.num_faces(); ++f)
      if (m.labels.face_label[static_cast<std::size_t>(f)] != tests[t].label) {
        keep.push_back(f);
        remaining.insert(m.labels.names[static_cast<std::size_t>(m.labels.face_label[static_cast<std::size_t>(f)])]);
      }
    Mesh q;
    q.V = m.mesh.V;
    q.F.resize(static_cast<Eigen::Index>(keep.size()), 3);
    for (std::size_t k = 0; k < keep.size(); ++k) q.F.row(static_cast<Eigen::Index>(k)) = m.mesh.F.row(keep[k]);
    q.face_node.assign(keep.size(), 0);
    q.nodes = {"query"};
    SuggestOptions so = o.suggest;
    so.exclude_model = records[static_cast<std::size_t>(tests[t].model)].id;
    const auto t0 = std::chrono::steady_clock::now();
    SuggestResult r;
    try {
      r = suggest(prepare_query(analyze_mesh(std::move(q), qo), so), library, so);
    } catch (const InputError&) {
    }
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    bool hit4 = false, hit12 = false;
    for (std::size_t k = 0; k < r.suggestions.size() && k < 12; ++k) {
      double purity = 0;
      const std::string lab = label_of(r.suggestions[k], &purity);
      const bool right = lib_models[static_cast<std::size_t>(r.suggestions[k].model_index)].cls == m.cls && lab == cut_label;
      hit12 = hit12 || right;
      hit4 = hit4 || (right && k < 4);
      nov += remaining.count(lab) ? 0 : 1;
      ++nov_n;
      pur += purity;
      ++pur_n;
    }
    h4 += hit4;
    h12 += hit12;
    nsug += static_cast<double>(r.suggestions.size());
    auto& pc = per_class[m.cls];
    pc[0] += hit4;
    pc[1] += hit12;
    pc[2] += 1;
    if (progress) progress(files.size() + t + 1, files.size() + tests.size());
  }
  res.count = static_cast<int>(tests.size());
  if (res.count > 0) {
    res.hit_at_4 = h4 / res.count;
    res.hit_at_12 = h12 / res.count;
    res.mean_suggestions = nsug / res.count;
    std::nth_element(times.begin(), times.begin() + static_cast<std::ptrdiff_t>(times.size() / 2), times.end());
    res.seconds_per_query = times[times.size() / 2];
  }
  res.novelty_at_12 = nov_n ? nov / static_cast<double>(nov_n) : 0;
  res.purity = pur_n ? pur / static_cast<double>(pur_n) : 0;
  res.per_class = nlohmann::json::object();
  for (const auto& [cls, v] : per_class)
    res.per_class[cls] = {{"hit_at_4", v[0] / v[2]}, {"hit_at_12", v[1] / v[2]}, {"count", static_cast<int>(v[2])}};
  return res;
}

nlohmann::json to_json(const SuggestionEvalResult& r) {
  return {{"hit_at_4", r.hit_at_4},         {"hit_at_12", r.hit_at_12},
          {"novelty_at_12", r.novelty_at_12}, {"purity", r.purity},
          {"seconds_per_query", r.seconds_per_query}, {"mean_suggestions", r.mean_suggestions},
          {"count", r.count},               {"library_models", r.library_models},
          {"index_s_per_model", r.index_s_per_model}, {"per_class", r.per_class}};
}

}  // namespace inspire
