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
#include "eval/model_id.h"
#include "io/export_mesh.h"
#include "io/load_mesh.h"
#include "library/store.h"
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

// Majority ground-truth label (by area) of every segment of a library model.
std::vector<int> segment_majority(const Model& p, const SuggestionModel& sm) {
  std::vector<std::vector<double>> a(static_cast<std::size_t>(sm.num_segments), std::vector<double>(p.labels.names.size(), 0.0));
  for (int f = 0; f < p.mesh.num_faces() && f < static_cast<int>(sm.face_segment.size()); ++f) {
    const int seg = sm.face_segment[static_cast<std::size_t>(f)];
    if (seg >= 0 && seg < sm.num_segments)
      a[static_cast<std::size_t>(seg)][static_cast<std::size_t>(p.labels.face_label[static_cast<std::size_t>(f)])] += p.area[static_cast<std::size_t>(f)];
  }
  std::vector<int> out;
  for (const auto& v : a) out.push_back(static_cast<int>(std::max_element(v.begin(), v.end()) - v.begin()));
  return out;
}

Model read_model(const fs::path& file) {
  Model m;
  m.path = file;
  m.cls = file.parent_path().filename().string();
  m.mesh = load_mesh(file).mesh;
  m.labels = read_face_labels(labels_path_for(file), m.mesh.num_faces());
  m.area = face_areas(m.mesh);
  return m;
}

struct BuiltLibrary {
  std::vector<Model> models;                 // models[i] is library model i
  std::unique_ptr<SuggestionLibrary> library;
  double seconds_per_model = 0;              // analysis (0 for a stored library)
  int samples = 0;                           // samples per model of the library (0: analysis default)
};

// Analyzes every labeled model of the folder (segmentation and local signatures included).
BuiltLibrary analyze_folder(const std::vector<fs::path>& files, const SuggestionEvalOptions& o, const ProgressFn& progress,
                            std::size_t total) {
  AnalyzeOptions ao = o.analyze;
  ao.library_stages = true;
  ao.parallel = false;
  std::vector<std::optional<Model>> models(files.size());
  std::vector<std::optional<ShapeAnalysis>> analyses(files.size());
  std::atomic<std::size_t> done{0};
  tbb::parallel_for(std::size_t{0}, files.size(), [&](std::size_t i) {
    try {
      Model m = read_model(files[i]);
      ShapeAnalysis a = analyze_mesh(m.mesh, ao);
      a.mesh = Mesh();
      analyses[i] = std::move(a);
      models[i] = std::move(m);
    } catch (const std::exception&) {
    }
    if (progress) progress(++done, total);
  });
  BuiltLibrary b;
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
    if (!a.removal.d3.empty()) sm.removal = std::make_shared<const RemovalSignatures>(std::move(a.removal));
    finish_segment_stats(sm);
    sms.push_back(std::move(sm));
    secs += a.seconds;
    b.models.push_back(std::move(*models[i]));
  }
  b.seconds_per_model = b.models.empty() ? 0 : secs / static_cast<double>(b.models.size());
  b.library = std::make_unique<SuggestionLibrary>(LibraryIndex::from_signatures(records, d3, d2), std::move(sms));
  return b;
}

// The library as indexed in `o.library`; its models must be exactly the folder's labeled meshes.
BuiltLibrary stored_library(const std::vector<fs::path>& files, const SuggestionEvalOptions& o, const ProgressFn& progress,
                            std::size_t total) {
  const LibraryStore store = LibraryStore::open(o.library, OpenMode::kReadOnly);
  BuiltLibrary b;
  b.library = std::make_unique<SuggestionLibrary>(SuggestionLibrary::load(store));
  if (auto n = store.meta_get("samples")) b.samples = std::stoi(*n);
  std::map<fs::path, std::size_t> by_path;
  for (std::size_t i = 0; i < files.size(); ++i) by_path[fs::weakly_canonical(files[i])] = i;
  const SuggestionLibrary& lib = *b.library;
  std::vector<std::size_t> file_of(static_cast<std::size_t>(lib.size()));
  std::set<std::size_t> covered;
  for (int i = 0; i < lib.size(); ++i) {
    const fs::path p = fs::weakly_canonical(lib.index().models()[static_cast<std::size_t>(i)].path);
    const auto it = by_path.find(p);
    if (it == by_path.end())
      throw InputError(o.library.string() + ": model " + p.string() + " is not a labeled mesh of the evaluated folder");
    file_of[static_cast<std::size_t>(i)] = it->second;
    covered.insert(it->second);
  }
  if (covered.size() != files.size())
    throw InputError(o.library.string() + ": " + std::to_string(files.size() - covered.size()) +
                     " labeled meshes of the folder are not in the library (or lack segments and local signatures); "
                     "run `inspire index` on the folder first");
  std::vector<std::optional<Model>> models(static_cast<std::size_t>(lib.size()));
  std::atomic<std::size_t> done{0};
  tbb::parallel_for(std::size_t{0}, models.size(), [&](std::size_t i) {
    models[i] = read_model(files[file_of[i]]);
    if (progress) progress(++done, total);
  });
  for (auto& m : models) b.models.push_back(std::move(*m));
  return b;
}

// The labeled models of a query folder (--query-data), in file order.
std::vector<Model> read_query_folder(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw InputError(dir.string() + ": not a folder");
  std::vector<Model> out;
  for (const fs::path& f : collect_mesh_files({dir}))
    if (fs::exists(labels_path_for(f))) out.push_back(read_model(f));
  if (out.empty()) throw InputError(dir.string() + ": no meshes with <id>_labels.txt found (the queries need part labels)");
  return out;
}

// The hits and novelty of one half of the tests.
struct HalfTally {
  double hit4 = 0, hit12 = 0, novel = 0;
  long long shown = 0;
  int count = 0;
  nlohmann::json to_json() const {
    return {{"count", count}, {"hit_at_4", count ? hit4 / count : 0.0}, {"hit_at_12", count ? hit12 / count : 0.0},
            {"novelty_at_12", shown ? novel / static_cast<double>(shown) : 0.0}};
  }
};

}  // namespace

namespace {

// The tests of `models`: (model, label) with the label covering min_label_share to
// max_label_share of the model's area, in file order whatever the models' order (so that
// max_queries picks the same tests), every k-th kept for max_queries.
std::vector<Test> make_tests(const std::vector<Model>& models, const SuggestionEvalOptions& o) {
  std::vector<int> by_path(models.size());
  std::iota(by_path.begin(), by_path.end(), 0);
  std::sort(by_path.begin(), by_path.end(), [&](int a, int b) {
    return models[static_cast<std::size_t>(a)].path < models[static_cast<std::size_t>(b)].path;
  });
  std::vector<Test> tests;
  for (int mi : by_path) {
    const Model& m = models[static_cast<std::size_t>(mi)];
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
  return tests;
}

// What every test reads: the library, its models with their labels, and the query analysis.
struct TestContext {
  const SuggestionLibrary& library;
  const std::vector<Model>& lib_models;
  const std::vector<std::vector<int>>& majority;  // per library model and segment: its majority label
  const SuggestionEvalOptions& options;
  AnalyzeOptions query_analysis;
};

// One suggestion judged: its majority label, purity, and whether it is right.
struct Judged {
  std::string label;
  double purity = 0;
  bool same_class = false, right = false;
};

// The outcome of one test.
struct TestOutcome {
  SuggestResult page;
  std::vector<Judged> judged;  // one per suggestion
  std::set<std::string> remaining;  // labels left on the cut query
  int hit_rank = 0;            // first right suggestion, 1-based (0: none)
  std::string miss;            // why it missed hit@12 (SuggestionEvalResult::misses), or empty
  int same_class = 0, with_part = 0;  // same-class models examined, and those with the cut part
  double seconds = 0;          // the suggestion request
};

Judged judge(const Suggestion& s, const Model& query, const std::string& cut_label, const TestContext& c) {
  const Model& p = c.lib_models[static_cast<std::size_t>(s.model_index)];
  std::vector<double> a(p.labels.names.size(), 0.0);
  double total = 0;
  for (int f : s.faces) {
    a[static_cast<std::size_t>(p.labels.face_label[static_cast<std::size_t>(f)])] += p.area[static_cast<std::size_t>(f)];
    total += p.area[static_cast<std::size_t>(f)];
  }
  const auto best = std::max_element(a.begin(), a.end()) - a.begin();
  Judged j;
  j.purity = total > 0 ? a[static_cast<std::size_t>(best)] / total : 0;
  j.label = p.labels.names[static_cast<std::size_t>(best)];
  j.same_class = p.cls == query.cls;
  j.right = j.same_class && j.label == cut_label;
  return j;
}

// Why a test missed: no same-class model was examined ("retrieval"; models turned down by the
// model threshold count as examined), none has a segment of the cut label ("segmentation"),
// one has but it was not offered ("threshold"), or it was offered below rank 12 ("ranking").
void explain_miss(TestOutcome& t, const Model& query, const std::string& cut_label, const TestContext& c) {
  const SuggestTuning& tuning = c.options.suggest.tuning;
  for (const SuggestModelReport& mr : t.page.models) {
    if ((mr.suggestions == 0 && !mr.unclear) || c.lib_models[static_cast<std::size_t>(mr.model_index)].cls != query.cls) continue;
    ++t.same_class;
    const SuggestionModel& sm = c.library.model(mr.model_index);
    const Model& p = c.lib_models[static_cast<std::size_t>(mr.model_index)];
    const auto& maj = c.majority[static_cast<std::size_t>(mr.model_index)];
    bool has = false;
    for (int seg = 0; seg < sm.num_segments; ++seg) {
      const float share = sm.segment_share[static_cast<std::size_t>(seg)];
      has = has || (p.labels.names[static_cast<std::size_t>(maj[static_cast<std::size_t>(seg)])] == cut_label &&
                    share >= tuning.min_segment_share && share <= tuning.max_segment_share);
    }
    t.with_part += has;
  }
  if (t.hit_rank >= 1 && t.hit_rank <= 12) return;
  t.miss = t.same_class == 0 ? "retrieval" : t.with_part == 0 ? "segmentation" : t.hit_rank == 0 ? "threshold" : "ranking";
}

// Cuts `label` out of model `m`, asks for suggestions (with library model `own`, m itself when
// the queries are the library's own, left out; -1: none), and judges the page.
TestOutcome run_test(const Model& m, int label, int own, const TestContext& c) {
  TestOutcome t;
  const std::string& cut_label = m.labels.names[static_cast<std::size_t>(label)];
  std::vector<int> keep;
  for (int f = 0; f < m.mesh.num_faces(); ++f)
    if (m.labels.face_label[static_cast<std::size_t>(f)] != label) {
      keep.push_back(f);
      t.remaining.insert(m.labels.names[static_cast<std::size_t>(m.labels.face_label[static_cast<std::size_t>(f)])]);
    }
  // The cut query holds only the vertices its faces use, as a mesh saved without the part
  // would: nothing of the cut part (its extent, say) reaches the query's analysis.
  Mesh q = extract_faces(m.mesh, keep);
  q.nodes = {"query"};
  SuggestOptions so = c.options.suggest;
  if (own >= 0) so.exclude_model = c.library.index().models()[static_cast<std::size_t>(own)].id;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    t.page = suggest(prepare_query(analyze_mesh(std::move(q), c.query_analysis), so), c.library, so);
  } catch (const InputError&) {
  }
  t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (std::size_t k = 0; k < t.page.suggestions.size(); ++k) {
    t.judged.push_back(judge(t.page.suggestions[k], m, cut_label, c));
    if (t.judged.back().right && t.hit_rank == 0) t.hit_rank = static_cast<int>(k) + 1;
  }
  explain_miss(t, m, cut_label, c);
  return t;
}

// --per-test record of one test: its page and every examined model's segments in their order
// (most novel first), each with its majority label, score, order key, relative mean and local
// removal gain (0: not tested).
nlohmann::json test_record(const Model& m, const std::string& cut_label, const TestOutcome& t, const TestContext& c) {
  nlohmann::json page = nlohmann::json::array();
  for (std::size_t k = 0; k < t.page.suggestions.size(); ++k) {
    const Suggestion& sg = t.page.suggestions[k];
    const Judged& j = t.judged[k];
    page.push_back({{"id", sg.id}, {"model_rank", sg.model_rank}, {"novelty", sg.novelty}, {"score", sg.score},
                    {"share", sg.share}, {"similarity", sg.retrieval_similarity}, {"same_class", j.same_class},
                    {"label", j.label}, {"right", j.right}, {"on_query", t.remaining.count(j.label) > 0},
                    {"purity", j.purity}});
  }
  nlohmann::json examined = nlohmann::json::array();
  for (const SuggestModelReport& mr : t.page.models) {
    const Model& p = c.lib_models[static_cast<std::size_t>(mr.model_index)];
    const auto& maj = c.majority[static_cast<std::size_t>(mr.model_index)];
    nlohmann::json segs = nlohmann::json::array();
    for (const SegmentScore& sc : mr.segment_scores)
      segs.push_back({{"segment", sc.segment}, {"label", p.labels.names[static_cast<std::size_t>(maj[static_cast<std::size_t>(sc.segment)])]},
                      {"score", sc.score}, {"order", sc.order}, {"relative", sc.relative}, {"local_gain", sc.local_gain},
                      {"share", c.library.model(mr.model_index).segment_share[static_cast<std::size_t>(sc.segment)]}});
    examined.push_back({{"model_rank", mr.model_rank}, {"model_index", mr.model_index}, {"class", p.cls},
                        {"suggestions", mr.suggestions}, {"repeats", mr.repeats}, {"unclear", mr.unclear}, {"segments", segs}});
  }
  return {{"model", m.path.string()}, {"class", m.cls}, {"label", cut_label}, {"hit_rank", t.hit_rank},
          {"miss", t.miss}, {"models_examined", t.page.models.size()}, {"same_class_models", t.same_class},
          {"same_class_models_with_part", t.with_part}, {"query_scale", t.page.query_scale},
          {"suggestions", page}, {"models", examined}};
}

// The figures of all tests and of each half (model id parity).
struct Tally {
  double h4 = 0, h12 = 0, nov = 0, pur = 0, nsug = 0;
  long long nov_n = 0, pur_n = 0;
  std::array<HalfTally, 2> halves;
  std::vector<double> times;
  std::map<std::string, std::array<double, 3>> per_class;
  std::map<std::string, int> misses;

  void add(const Model& m, const TestOutcome& t) {
    HalfTally& half = halves[static_cast<std::size_t>(model_id_of(m.path) % 2)];
    for (std::size_t k = 0; k < t.judged.size() && k < 12; ++k) {
      const bool novel = !t.remaining.count(t.judged[k].label);
      nov += novel;
      half.novel += novel;
      ++nov_n;
      ++half.shown;
      pur += t.judged[k].purity;
      ++pur_n;
    }
    const bool hit12 = t.hit_rank >= 1 && t.hit_rank <= 12, hit4 = t.hit_rank >= 1 && t.hit_rank <= 4;
    if (!t.miss.empty()) ++misses[t.miss];
    times.push_back(t.seconds);
    h4 += hit4;
    h12 += hit12;
    half.hit4 += hit4;
    half.hit12 += hit12;
    ++half.count;
    nsug += static_cast<double>(t.page.suggestions.size());
    auto& pc = per_class[m.cls];
    pc[0] += hit4;
    pc[1] += hit12;
    pc[2] += 1;
  }

  void finish(SuggestionEvalResult& res) {
    res.misses = nlohmann::json::object();
    for (const auto& [k, v] : misses) res.misses[k] = v;
    res.count = static_cast<int>(times.size());
    if (res.count > 0) {
      res.hit_at_4 = h4 / res.count;
      res.hit_at_12 = h12 / res.count;
      res.mean_suggestions = nsug / res.count;
      std::nth_element(times.begin(), times.begin() + static_cast<std::ptrdiff_t>(times.size() / 2), times.end());
      res.seconds_per_query = times[times.size() / 2];
    }
    res.novelty_at_12 = nov_n ? nov / static_cast<double>(nov_n) : 0;
    res.purity = pur_n ? pur / static_cast<double>(pur_n) : 0;
    res.halves = {{"rule", "model id parity (the last number in the file name)"},
                  {"even", halves[0].to_json()}, {"odd", halves[1].to_json()}};
    res.per_class = nlohmann::json::object();
    for (const auto& [cls, v] : per_class)
      res.per_class[cls] = {{"hit_at_4", v[0] / v[2]}, {"hit_at_12", v[1] / v[2]}, {"count", static_cast<int>(v[2])}};
  }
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

  // 1. The library: every model analyzed with segmentation and local signatures (or read from
  // an indexed library of the folder); the queries: its own models, or the query folder's.
  const BuiltLibrary built = o.library.empty() ? analyze_folder(files, o, progress, files.size())
                                               : stored_library(files, o, progress, files.size());
  const std::vector<Model> query_folder = o.query_dir.empty() ? std::vector<Model>() : read_query_folder(o.query_dir);
  const std::vector<Model>& queries = o.query_dir.empty() ? built.models : query_folder;
  std::vector<std::vector<int>> majority;
  for (int i = 0; i < built.library->size(); ++i)
    majority.push_back(segment_majority(built.models[static_cast<std::size_t>(i)], built.library->model(i)));
  TestContext context{*built.library, built.models, majority, o, o.analyze};
  context.query_analysis.library_stages = false;
  context.query_analysis.parallel = true;
  if (built.samples > 0) context.query_analysis.sampling.count = built.samples;

  // 2. The tests, 3. each run and judged, 4. the figures.
  const std::vector<Test> tests = make_tests(queries, o);
  SuggestionEvalResult res;
  res.library_models = static_cast<int>(built.models.size());
  res.index_s_per_model = built.seconds_per_model;
  res.tests = nlohmann::json::array();
  Tally tally;
  for (std::size_t t = 0; t < tests.size(); ++t) {
    const Model& m = queries[static_cast<std::size_t>(tests[t].model)];
    const TestOutcome outcome = run_test(m, tests[t].label, o.query_dir.empty() ? tests[t].model : -1, context);
    tally.add(m, outcome);
    if (o.per_test) res.tests.push_back(test_record(m, m.labels.names[static_cast<std::size_t>(tests[t].label)], outcome, context));
    if (progress) progress(files.size() + t + 1, files.size() + tests.size());
  }
  tally.finish(res);
  return res;
}

nlohmann::json to_json(const SuggestionEvalResult& r) {
  nlohmann::json j = {{"hit_at_4", r.hit_at_4},         {"hit_at_12", r.hit_at_12},
          {"novelty_at_12", r.novelty_at_12}, {"purity", r.purity},
          {"seconds_per_query", r.seconds_per_query}, {"mean_suggestions", r.mean_suggestions},
          {"count", r.count},               {"library_models", r.library_models},
          {"index_s_per_model", r.index_s_per_model}, {"per_class", r.per_class},
          {"misses", r.misses}, {"halves", r.halves}};
  if (!r.tests.empty()) j["tests"] = r.tests;
  return j;
}

}  // namespace inspire
