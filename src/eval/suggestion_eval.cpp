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
#include "eval/eval_library.h"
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
  bool distractor = false;  // an unlabeled library model (--distractors): no mesh, no labels
};

struct Test {
  int model;
  int label;
};

// Majority ground-truth label (by area) of every segment of a library model (none for a
// distractor).
std::vector<int> segment_majority(const Model& p, const SuggestionModel& sm) {
  if (p.distractor) return {};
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

// The library (eval/eval_library.h) with its models' labels: models[i] is library model i.
struct BuiltLibrary {
  std::vector<Model> models;
  EvalLibrary eval;
};

// The labeled meshes of the folder and the distractors' meshes, analyzed or read from the
// stored library o.library (which must hold every labeled mesh).
BuiltLibrary build_library(const std::vector<fs::path>& labeled, const std::vector<fs::path>& distractors,
                           const SuggestionEvalOptions& o, const ProgressFn& progress) {
  std::vector<fs::path> files = labeled;
  files.insert(files.end(), distractors.begin(), distractors.end());
  EvalLibraryOptions lo;
  lo.analyze = o.analyze;
  lo.library = o.library;
  BuiltLibrary b{{}, build_eval_library(files, lo, progress)};
  int missing = 0;
  for (std::size_t i = 0; i < labeled.size(); ++i) missing += b.eval.file_model[i] < 0;
  if (!o.library.empty() && missing > 0)
    throw InputError(o.library.string() + ": " + std::to_string(missing) +
                     " labeled meshes of the folder are not in the library (or lack segments and local signatures); "
                     "run `inspire index` on the folder first");
  b.models.resize(static_cast<std::size_t>(b.eval.library->size()));
  std::vector<std::size_t> labeled_files;
  for (std::size_t i = 0; i < files.size(); ++i) {
    const int m = b.eval.file_model[i];
    if (m < 0) continue;
    Model& model = b.models[static_cast<std::size_t>(m)];
    model.path = files[i];
    model.cls = files[i].parent_path().filename().string();
    model.distractor = i >= labeled.size();
    if (!model.distractor) labeled_files.push_back(i);
  }
  tbb::parallel_for(std::size_t{0}, labeled_files.size(), [&](std::size_t k) {
    const std::size_t i = labeled_files[k];
    b.models[static_cast<std::size_t>(b.eval.file_model[i])] = read_model(files[i]);
  });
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
  long long shown = 0;  // labeled suggestions among the first 12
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
    if (m.distractor) continue;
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

// One suggestion judged: its majority label, purity, and whether it is right (a distractor's
// is neither right nor wrong: no label).
struct Judged {
  std::string label;
  double purity = 0;
  bool same_class = false, right = false;
  bool distractor = false;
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
  if (p.distractor) return Judged{"", 0, false, false, true};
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
    const Model& lm = c.lib_models[static_cast<std::size_t>(mr.model_index)];
    if ((mr.suggestions == 0 && !mr.unclear) || lm.distractor || lm.cls != query.cls) continue;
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
                    {"purity", j.purity}, {"distractor", j.distractor}});
  }
  nlohmann::json examined = nlohmann::json::array();
  for (const SuggestModelReport& mr : t.page.models) {
    const Model& p = c.lib_models[static_cast<std::size_t>(mr.model_index)];
    const auto& maj = c.majority[static_cast<std::size_t>(mr.model_index)];
    nlohmann::json segs = nlohmann::json::array();
    for (const SegmentScore& sc : mr.segment_scores)
      segs.push_back({{"segment", sc.segment},
                      {"label", p.distractor ? std::string() : p.labels.names[static_cast<std::size_t>(maj[static_cast<std::size_t>(sc.segment)])]},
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
  long long nov_n = 0, pur_n = 0, first12 = 0, distractors = 0;
  std::array<HalfTally, 2> halves;
  std::vector<double> times;
  std::map<std::string, std::array<double, 3>> per_class;
  std::map<std::string, int> misses;

  void add(const Model& m, const TestOutcome& t) {
    HalfTally& half = halves[static_cast<std::size_t>(model_id_of(m.path) % 2)];
    for (std::size_t k = 0; k < t.judged.size() && k < 12; ++k) {
      ++first12;
      if (t.judged[k].distractor) {
        ++distractors;
        continue;
      }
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
    res.distractor_share = first12 ? static_cast<double>(distractors) / static_cast<double>(first12) : 0;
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
  std::vector<fs::path> distractors;
  for (const fs::path& d : o.distractors) {
    if (!fs::is_directory(d)) throw InputError(d.string() + ": not a folder");
    for (const fs::path& f : collect_mesh_files({d}))
      if (!std::binary_search(files.begin(), files.end(), f)) distractors.push_back(f);
  }
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));

  // 1. The library: every model analyzed with segmentation and local signatures (or read from
  // an indexed library of the folder), distractors included; the queries: its own models, or
  // the query folder's.
  const BuiltLibrary built = build_library(files, distractors, o, progress);
  const SuggestionLibrary& library = *built.eval.library;
  const std::vector<Model> query_folder = o.query_dir.empty() ? std::vector<Model>() : read_query_folder(o.query_dir);
  const std::vector<Model>& queries = o.query_dir.empty() ? built.models : query_folder;
  std::vector<std::vector<int>> majority;
  for (int i = 0; i < library.size(); ++i)
    majority.push_back(segment_majority(built.models[static_cast<std::size_t>(i)], library.model(i)));
  TestContext context{library, built.models, majority, o, o.analyze};
  context.query_analysis.library_stages = false;
  context.query_analysis.parallel = true;
  if (built.eval.samples > 0) context.query_analysis.sampling.count = built.eval.samples;

  // 2. The tests, 3. each run and judged, 4. the figures.
  const std::vector<Test> tests = make_tests(queries, o);
  SuggestionEvalResult res;
  res.library_models = static_cast<int>(built.models.size());
  for (const Model& m : built.models) res.distractors += m.distractor;
  res.index_s_per_model = built.eval.seconds_per_model;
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
  if (r.distractors > 0) {
    j["distractor_share"] = r.distractor_share;
    j["distractors"] = r.distractors;
  }
  if (!r.tests.empty()) j["tests"] = r.tests;
  return j;
}

}  // namespace inspire
