#include "eval/completion_eval.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <limits>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <numeric>
#include <random>
#include <thread>

#include "core/error.h"
#include "eval/eval_library.h"
#include "eval/labeled_model.h"
#include "eval/model_id.h"
#include "geometry/normalize.h"
#include "geometry/ray_scene.h"
#include "io/export_mesh.h"
#include "io/load_mesh.h"
#include "library/indexer.h"
#include "sampling/sample_surface.h"
#include "segmentation/face_graph.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

double diagonal(const Mesh& m) {
  if (m.num_faces() == 0) return 0;
  Vec3 lo = Vec3::Constant(std::numeric_limits<float>::max()), hi = -lo;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const Vec3 v = m.V.row(m.F(f, k));
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  return (hi - lo).norm();
}

double total_area(const std::vector<float>& area, const std::vector<int>& faces) {
  double a = 0;
  for (int f : faces) a += area[static_cast<std::size_t>(f)];
  return a;
}

// One part to cut: its faces and what it is.
struct Part {
  std::vector<int> faces;
  std::string name;  // "label <name>" or "shells <count>"
  double share = 0;  // of the model's area
};

// The parts of one model that may be tested: its labels covering min_part_share..max_labeled_share
// of the area, or without labels its shell groups covering min_part_share..max_shell_share.
std::vector<Part> parts_of(const fs::path& file, const Mesh& mesh, const CompletionEvalOptions& o) {
  const std::vector<float> area = face_areas(mesh);
  const double total = std::accumulate(area.begin(), area.end(), 0.0);
  std::vector<Part> parts;
  if (total <= 0) return parts;
  if (fs::exists(labels_path_for(file))) {
    const FaceLabels labels = read_face_labels(labels_path_for(file), mesh.num_faces());
    std::vector<std::vector<int>> faces(labels.names.size());
    for (int f = 0; f < mesh.num_faces(); ++f) faces[static_cast<std::size_t>(labels.face_label[static_cast<std::size_t>(f)])].push_back(f);
    for (std::size_t l = 0; l < faces.size(); ++l) {
      const double share = total_area(area, faces[l]) / total;
      if (share >= o.min_part_share && share <= o.max_labeled_share) parts.push_back({faces[l], "label " + labels.names[l], share});
    }
    return parts;
  }
  for (std::vector<int>& g : shell_groups(mesh, o.mirror_tolerance)) {
    const double share = total_area(area, g) / total;
    if (share >= o.min_part_share && share <= o.max_shell_share) parts.push_back({std::move(g), "shells", share});
  }
  return parts;
}

// Library models' meshes as load_mesh gives them, loaded once and kept (the most recent
// kMaxKept). Thread-safe.
class MeshCache {
 public:
  explicit MeshCache(const std::vector<fs::path>& files) : files_(files) {}
  std::shared_ptr<const Mesh> get(int model) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (auto it = kept_.find(model); it != kept_.end()) return it->second;
    }
    auto mesh = std::make_shared<const Mesh>(load_mesh(files_[static_cast<std::size_t>(model)]).mesh);
    std::lock_guard<std::mutex> lock(mutex_);
    if (kept_.emplace(model, mesh).second) {
      order_.push_back(model);
      if (order_.size() > kMaxKept) {
        kept_.erase(order_.front());
        order_.pop_front();
      }
    }
    return mesh;
  }

 private:
  static constexpr std::size_t kMaxKept = 256;
  const std::vector<fs::path>& files_;
  std::mutex mutex_;
  std::map<int, std::shared_ptr<const Mesh>> kept_;
  std::list<int> order_;
};

// One placed suggestion, judged.
struct Placed {
  bool confident = false;
  bool same_class = false;
  bool fill = false;
  FillCoverage coverage;
  std::string method;
};

struct TestOutcome {
  std::vector<Placed> placed;  // the first options.placed suggestions
  std::vector<std::string> ids;
  int suggestions = 0;
  int fill_rank = 0;  // first fill, 1-based (0: none)
  double seconds = 0;
};

struct Context {
  const EvalLibrary& lib;
  const CompletionEvalOptions& options;
  AnalyzeOptions query_analysis;
  MeshCache& meshes;
};

Eigen::Matrix4f matrix_of(const Similarity& s) {
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  m.topLeftCorner<3, 3>() *= s.scale;
  m.topRightCorner<3, 1>() = s.translation;
  return m;
}

// Places suggestion `s` on the cut `query` as the UI's Add does (server/part_ops.h): the
// automatic placement when it is confident, else the part carried from its model's unit cube
// into the query's; then judges it against the cut part.
Placed place_and_judge(const Suggestion& s, const Mesh& query, const Mesh& cut_part, float distance,
                       const std::string& query_class, const Context& c) {
  Placed p;
  const ModelRecord& rec = c.lib.library->index().models()[static_cast<std::size_t>(s.model_index)];
  p.same_class = rec.class_name == query_class;
  const std::shared_ptr<const Mesh> source = c.meshes.get(s.model_index);
  const Similarity q = unit_cube_transform(query);
  Eigen::Matrix4f transform = matrix_of(Similarity{1.0f / q.scale, -q.translation / q.scale}) * matrix_of(rec.transform);
  p.method = "unit-cube";
  try {
    const PlacementResult r = place_suggestion(query, *source, s.faces, c.options.placement);
    if (r.confident) {
      transform = r.transform;
      p.method = r.method;
      p.confident = true;
    }
  } catch (const InputError&) {
  }
  const Mesh part = transformed_part(*source, s.faces, transform);
  p.coverage = fill_coverage(cut_part, part, distance, c.options.fill_samples);
  p.fill = p.coverage.of_cut >= c.options.fill_share && p.coverage.of_placed >= c.options.fill_share;
  return p;
}

TestOutcome run_test(const Mesh& mesh, const Part& part, int own, const std::string& cls, const Context& c) {
  TestOutcome t;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<char> cut(static_cast<std::size_t>(mesh.num_faces()), 0);
  for (int f : part.faces) cut[static_cast<std::size_t>(f)] = 1;
  std::vector<int> keep;
  for (int f = 0; f < mesh.num_faces(); ++f)
    if (!cut[static_cast<std::size_t>(f)]) keep.push_back(f);
  // The cut query holds only the vertices its faces use, as a mesh saved without the part.
  Mesh query = extract_faces(mesh, keep);
  query.nodes = {"query"};
  query.face_node.assign(static_cast<std::size_t>(query.num_faces()), 0);
  const Mesh cut_part = extract_faces(mesh, part.faces);
  const float distance = c.options.fill_distance * static_cast<float>(diagonal(mesh));
  SuggestOptions so = c.options.suggest;
  if (!c.options.keep_model) so.exclude_model = c.lib.library->index().models()[static_cast<std::size_t>(own)].id;
  SuggestResult page;
  try {
    page = suggest(prepare_query(analyze_mesh(query, c.query_analysis), so), *c.lib.library, so);
  } catch (const InputError&) {
  }
  t.suggestions = static_cast<int>(page.suggestions.size());
  const std::size_t n = std::min(page.suggestions.size(), static_cast<std::size_t>(std::max(0, c.options.placed)));
  t.placed.resize(n);
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t k) {
    try {
      t.placed[k] = place_and_judge(page.suggestions[k], query, cut_part, distance, cls, c);
    } catch (const InputError& e) {
      t.placed[k].method = std::string("failed: ") + e.what();
    }
  });
  for (std::size_t k = 0; k < n; ++k) {
    t.ids.push_back(page.suggestions[k].id);
    if (t.placed[k].fill && t.fill_rank == 0) t.fill_rank = static_cast<int>(k) + 1;
  }
  t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return t;
}

// The figures of all tests or of one half.
struct Tally {
  int count = 0, fill4 = 0, fill12 = 0;
  nlohmann::json to_json() const {
    return {{"count", count}, {"fill_at_4", count ? static_cast<double>(fill4) / count : 0.0},
            {"fill_at_12", count ? static_cast<double>(fill12) / count : 0.0}};
  }
  void add(const TestOutcome& t) {
    ++count;
    fill4 += t.fill_rank >= 1 && t.fill_rank <= 4;
    fill12 += t.fill_rank >= 1 && t.fill_rank <= 12;
  }
};

nlohmann::json test_record(const fs::path& file, const Part& part, const TestOutcome& t) {
  nlohmann::json page = nlohmann::json::array();
  for (std::size_t k = 0; k < t.placed.size(); ++k) {
    const Placed& p = t.placed[k];
    page.push_back({{"id", t.ids[k]}, {"confident", p.confident}, {"method", p.method}, {"same_class", p.same_class},
                    {"of_cut", p.coverage.of_cut}, {"of_placed", p.coverage.of_placed}, {"fill", p.fill}});
  }
  return {{"model", file.string()}, {"part", part.name}, {"faces", part.faces.size()}, {"share", part.share},
          {"fill_rank", t.fill_rank}, {"suggestions", t.suggestions}, {"seconds", t.seconds}, {"page", page}};
}

}  // namespace

FillCoverage fill_coverage(const Mesh& cut, const Mesh& placed, float distance, int samples) {
  FillCoverage c;
  if (cut.num_faces() == 0 || placed.num_faces() == 0) return c;
  auto share_near = [&](const Mesh& from, const Mesh& to) {
    const SampleSet s = sample_surface(from, {samples, 7});
    if (s.size() == 0) return 0.0f;
    const RayScene scene(to);
    int near = 0;
    for (int i = 0; i < s.size(); ++i) near += scene.closest_point(s.P.row(i), distance).found();
    return static_cast<float>(near) / static_cast<float>(s.size());
  };
  c.of_cut = share_near(cut, placed);
  c.of_placed = share_near(placed, cut);
  return c;
}

std::vector<std::vector<int>> shell_groups(const Mesh& mesh, float tolerance) {
  const FaceGraph g = build_face_graph(mesh);
  const int np = g.num_pieces;
  std::vector<double> area(static_cast<std::size_t>(np), 0.0);
  std::vector<Eigen::Vector3d> centroid(static_cast<std::size_t>(np), Eigen::Vector3d::Zero());
  std::vector<std::vector<int>> faces(static_cast<std::size_t>(np));
  Vec3 lo = Vec3::Constant(std::numeric_limits<float>::max()), hi = -lo;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const std::size_t p = static_cast<std::size_t>(g.piece[static_cast<std::size_t>(f)]);
    const double a = g.area[static_cast<std::size_t>(f)];
    area[p] += a;
    centroid[p] += a * g.centroid.row(f).transpose().cast<double>();
    faces[p].push_back(f);
    for (int k = 0; k < 3; ++k) {
      lo = lo.cwiseMin(mesh.V.row(mesh.F(f, k)).transpose());
      hi = hi.cwiseMax(mesh.V.row(mesh.F(f, k)).transpose());
    }
  }
  for (int p = 0; p < np; ++p)
    if (area[static_cast<std::size_t>(p)] > 0) centroid[static_cast<std::size_t>(p)] /= area[static_cast<std::size_t>(p)];
  const Eigen::Vector3d mid = (0.5f * (lo + hi)).cast<double>();
  const double tol = tolerance * static_cast<double>((hi - lo).norm());
  // Pieces by area, to look for mirror images among those of about the same area only.
  std::vector<int> by_area(static_cast<std::size_t>(np));
  std::iota(by_area.begin(), by_area.end(), 0);
  std::sort(by_area.begin(), by_area.end(), [&](int a, int b) { return area[static_cast<std::size_t>(a)] < area[static_cast<std::size_t>(b)]; });
  std::vector<char> taken(static_cast<std::size_t>(np), 0);
  std::vector<std::vector<int>> groups;
  for (int p = 0; p < np; ++p) {  // pieces are numbered in face order
    if (taken[static_cast<std::size_t>(p)] || faces[static_cast<std::size_t>(p)].empty()) continue;
    taken[static_cast<std::size_t>(p)] = 1;
    std::vector<int> group = faces[static_cast<std::size_t>(p)];
    const double a = area[static_cast<std::size_t>(p)];
    for (int axis = 0; axis < 3; ++axis) {
      Eigen::Vector3d r = centroid[static_cast<std::size_t>(p)];
      r[axis] = 2 * mid[axis] - r[axis];
      if ((r - centroid[static_cast<std::size_t>(p)]).norm() < tol) continue;  // on the plane: its own image
      auto it = std::lower_bound(by_area.begin(), by_area.end(), 0.9 * a,
                                 [&](int q, double v) { return area[static_cast<std::size_t>(q)] < v; });
      int best = -1;
      double best_d = tol;
      for (; it != by_area.end() && area[static_cast<std::size_t>(*it)] <= 1.1 * a; ++it) {
        const double d = (centroid[static_cast<std::size_t>(*it)] - r).norm();
        if (!taken[static_cast<std::size_t>(*it)] && d < best_d) {
          best = *it;
          best_d = d;
        }
      }
      if (best < 0) continue;
      taken[static_cast<std::size_t>(best)] = 1;
      group.insert(group.end(), faces[static_cast<std::size_t>(best)].begin(), faces[static_cast<std::size_t>(best)].end());
    }
    std::sort(group.begin(), group.end());
    groups.push_back(std::move(group));
  }
  return groups;
}

CompletionEvalResult evaluate_completion(const fs::path& dir, const CompletionEvalOptions& o, const ProgressFn& progress) {
  if (!fs::is_directory(dir)) throw InputError(dir.string() + ": not a folder");
  const std::vector<fs::path> query_files = collect_mesh_files({dir});
  if (query_files.empty()) throw InputError(dir.string() + ": no mesh files found");
  std::vector<fs::path> files = query_files;
  for (const fs::path& d : o.distractors) {
    if (!fs::is_directory(d)) throw InputError(d.string() + ": not a folder");
    for (const fs::path& f : collect_mesh_files({d}))
      if (!std::binary_search(query_files.begin(), query_files.end(), f)) files.push_back(f);
  }
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));

  // 1. The library: the folder's models and the distractors (analyzed, or a stored library).
  EvalLibraryOptions lo;
  lo.analyze = o.analyze;
  lo.library = o.library;
  const EvalLibrary lib = build_eval_library(files, lo, progress);
  MeshCache meshes(lib.files);
  Context context{lib, o, o.analyze, meshes};
  context.query_analysis.library_stages = false;
  context.query_analysis.parallel = true;
  if (lib.samples > 0) context.query_analysis.sampling.count = lib.samples;

  // 2. The tests: the folder's models in a seeded order (the same for a given folder), each
  // with its parts, until max_queries tests are taken.
  std::vector<std::size_t> order(query_files.size());
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(o.seed);
  std::shuffle(order.begin(), order.end(), rng);
  CompletionEvalResult res;
  res.library_models = lib.library->size();
  res.index_s_per_model = lib.seconds_per_model;
  res.tests = nlohmann::json::array();
  Tally all;
  std::array<Tally, 2> halves;
  std::vector<double> times;
  long long placements = 0, confident = 0, same_class = 0, suggestions = 0;
  const std::size_t want = o.max_queries > 0 ? static_cast<std::size_t>(o.max_queries) : std::numeric_limits<std::size_t>::max();
  for (std::size_t i : order) {
    if (times.size() >= want) break;
    const int model = lib.file_model[i];
    if (model < 0) continue;
    Mesh mesh;
    std::vector<Part> parts;
    try {
      mesh = load_mesh(query_files[i]).mesh;
      parts = parts_of(query_files[i], mesh, o);
    } catch (const InputError&) {
    }
    std::shuffle(parts.begin(), parts.end(), rng);
    if (parts.size() > static_cast<std::size_t>(std::max(0, o.max_parts_per_model)))
      parts.resize(static_cast<std::size_t>(std::max(0, o.max_parts_per_model)));
    if (parts.empty()) ++res.models_without_tests;
    const std::string cls = query_files[i].parent_path().filename().string();
    for (const Part& part : parts) {
      if (times.size() >= want) break;
      const TestOutcome t = run_test(mesh, part, model, cls, context);
      all.add(t);
      halves[static_cast<std::size_t>(model_id_of(query_files[i]) % 2)].add(t);
      times.push_back(t.seconds);
      res.labeled_tests += part.name.rfind("label ", 0) == 0;
      suggestions += t.suggestions;
      for (const Placed& p : t.placed) {
        ++placements;
        confident += p.confident;
        same_class += p.same_class;
      }
      if (o.per_test) res.tests.push_back(test_record(query_files[i], part, t));
      if (progress && want != std::numeric_limits<std::size_t>::max()) progress(times.size(), want);
    }
  }
  res.count = all.count;
  if (res.count > 0) {
    res.fill_at_4 = static_cast<double>(all.fill4) / res.count;
    res.fill_at_12 = static_cast<double>(all.fill12) / res.count;
    res.mean_suggestions = static_cast<double>(suggestions) / res.count;
    std::nth_element(times.begin(), times.begin() + static_cast<std::ptrdiff_t>(times.size() / 2), times.end());
    res.seconds_per_test = times[times.size() / 2];
  }
  res.confident_share = placements ? static_cast<double>(confident) / static_cast<double>(placements) : 0;
  res.same_class_share = placements ? static_cast<double>(same_class) / static_cast<double>(placements) : 0;
  res.halves = {{"rule", "model id parity (the last number in the file name)"}, {"even", halves[0].to_json()},
                {"odd", halves[1].to_json()}};
  return res;
}

nlohmann::json to_json(const CompletionEvalResult& r) {
  nlohmann::json j = {{"fill_at_4", r.fill_at_4},
                      {"fill_at_12", r.fill_at_12},
                      {"confident_share", r.confident_share},
                      {"same_class_share", r.same_class_share},
                      {"seconds_per_test", r.seconds_per_test},
                      {"mean_suggestions", r.mean_suggestions},
                      {"count", r.count},
                      {"labeled_tests", r.labeled_tests},
                      {"library_models", r.library_models},
                      {"models_without_tests", r.models_without_tests},
                      {"index_s_per_model", r.index_s_per_model},
                      {"halves", r.halves}};
  if (!r.tests.empty()) j["tests"] = r.tests;
  return j;
}

}  // namespace inspire
