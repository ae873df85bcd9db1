#include "eval/segmentation_eval.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <chrono>
#include <ctime>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "core/error.h"
#include "descriptors/shape_diameter.h"
#include "eval/labeled_model.h"
#include "eval/part_overlap.h"
#include "eval/rand_index.h"
#include "geometry/normalize.h"
#include "io/load_mesh.h"
#include "library/indexer.h"
#include "sampling/sample_surface.h"
#include "segmentation/face_graph.h"
#include "segmentation/segment_mesh.h"
#include "segmentation/shell_parts.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

fs::path seg_dir_for(const fs::path& mesh) { return mesh.parent_path() / (mesh.stem().string() + "_seg"); }

int count_segments(const std::vector<int>& labels) {
  std::vector<int> s(labels);
  std::sort(s.begin(), s.end());
  return static_cast<int>(std::unique(s.begin(), s.end()) - s.begin());
}

// CPU time of the calling thread: on a shared machine it measures one core's work, where wall
// time would also count the time other processes held the core.
double thread_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

double since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// The part-overlap fields of a model, a class or the whole set, under their JSON names.
void put_part_overlap(nlohmann::json& j, double iou, double recall, double merged, double split) {
  j["part_iou_labels"] = iou;
  j["part_recall_labels"] = recall;
  j["part_merged_labels"] = merged;
  j["part_split_labels"] = split;
}

// The shells split between segments and the agreement with the scene-graph nodes.
void shell_figures(const Mesh& mesh, const SegmentationResult& seg, SegmentationModelScore& s) {
  const FaceGraph g = build_face_graph(mesh);
  s.shell_parts = seg.shell_parts;
  if (g.num_pieces >= 2) s.split_shells = static_cast<int>(std::lround(split_shell_share(g, seg.face_segment, 0.01, &s.shells) * s.shells));
  if (static_cast<int>(mesh.face_node.size()) == mesh.num_faces() && count_segments(mesh.face_node) >= 2)
    s.rand_index_error_nodes = rand_index_error(seg.face_segment, mesh.face_node);
}

}  // namespace

std::vector<std::vector<int>> read_human_segmentations(const fs::path& mesh, int faces) {
  std::vector<std::vector<int>> out;
  const fs::path dir = seg_dir_for(mesh);
  if (!fs::is_directory(dir)) return out;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".seg") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const fs::path& f : files) {
    std::ifstream in(f);
    if (!in) throw InputError(f.string() + ": cannot open segmentation file");
    std::vector<int> labels;
    labels.reserve(static_cast<std::size_t>(std::max(0, faces)));
    std::string line;
    while (std::getline(in, line)) {
      std::size_t a = line.find_first_not_of(" \t\r");
      if (a == std::string::npos) continue;
      char* end = nullptr;
      const long v = std::strtol(line.c_str() + a, &end, 10);
      if (end == line.c_str() + a) throw InputError(f.string() + ": line " + std::to_string(labels.size() + 1) + " is not an integer");
      labels.push_back(static_cast<int>(v));
    }
    if (static_cast<int>(labels.size()) != faces)
      throw InputError(f.string() + ": " + std::to_string(labels.size()) + " segment numbers for a mesh of " +
                       std::to_string(faces) + " faces");
    out.push_back(std::move(labels));
  }
  return out;
}

std::vector<int> label_pieces(const Mesh& mesh, const std::vector<int>& face_label) {
  if (static_cast<int>(face_label.size()) != mesh.num_faces())
    throw InputError("label pieces: " + std::to_string(face_label.size()) + " labels for " + std::to_string(mesh.num_faces()) +
                     " faces");
  const FaceGraph g = build_face_graph(mesh);
  return face_label_components(g, face_label);
}

SegmentationEvalResult evaluate_segmentation(const fs::path& dir, const SegmentationEvalOptions& o, const ProgressFn& progress) {
  if (!fs::is_directory(dir)) throw InputError(dir.string() + ": not a folder");
  std::vector<fs::path> files;
  for (const fs::path& f : collect_mesh_files({dir}))
    if (fs::is_directory(seg_dir_for(f)) || fs::exists(labels_path_for(f))) files.push_back(f);
  // A folder without references (the broad set, game assets): every mesh, for the shell and
  // node figures alone.
  if (files.empty()) files = collect_mesh_files({dir});
  if (files.empty()) throw InputError(dir.string() + ": no meshes found");
  if (o.max_queries > 0 && static_cast<std::size_t>(o.max_queries) < files.size()) {
    std::vector<fs::path> sub;
    const double step = static_cast<double>(files.size()) / o.max_queries;
    for (int k = 0; k < o.max_queries; ++k) sub.push_back(files[static_cast<std::size_t>(k * step)]);
    files.swap(sub);
  }
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));

  std::vector<std::optional<SegmentationModelScore>> scores(files.size());
  std::vector<std::string> errors(files.size());
  std::atomic<std::size_t> done{0};
  // One model per task and every stage single-threaded inside it, so the timings are one core's.
  tbb::parallel_for(std::size_t{0}, files.size(), std::size_t{1}, [&](std::size_t i) {
    try {
      const auto t0 = std::chrono::steady_clock::now();
      SegmentationModelScore s;
      s.path = files[i].string();
      s.class_name = files[i].parent_path().filename().string();
      Mesh mesh = load_mesh(files[i]).mesh;
      s.faces = mesh.num_faces();
      const std::vector<std::vector<int>> humans = read_human_segmentations(files[i], s.faces);
      std::optional<FaceLabels> labels;
      if (fs::exists(labels_path_for(files[i]))) labels = read_face_labels(labels_path_for(files[i]), s.faces);
      // As analyze_mesh does it for a library model (without the signatures).
      normalize_to_unit_cube(mesh);
      SampleSet samples = sample_surface(mesh, o.analyze.sampling);
      if (samples.size() < 2) throw InputError("the mesh has no surface area to sample");
      ShapeDiameterOptions sdf = o.analyze.sdf;
      sdf.parallel = false;
      compute_shape_diameter(mesh, samples, sdf);
      s.analysis_seconds = since(t0);
      SegmentationOptions so = o.analyze.segmentation;
      so.transfer.parallel = false;
      const double c0 = thread_cpu_seconds();
      const SegmentationResult seg = segment_mesh(mesh, samples, so);
      s.seconds = thread_cpu_seconds() - c0;
      s.wall_seconds = seg.timings.total;
      s.segments = seg.num_segments;
      s.human_segmentations = static_cast<int>(humans.size());
      s.rand_index_error = humans.empty() ? -1.0 : rand_index_error_mean(seg.face_segment, humans);
      shell_figures(mesh, seg, s);
      for (const auto& h : humans) s.human_segments += count_segments(h);
      if (!humans.empty()) s.human_segments /= static_cast<double>(humans.size());
      if (labels) {
        const std::vector<int> pieces = label_pieces(mesh, labels->face_label);
        s.rand_index_error_labels = rand_index_error(seg.face_segment, pieces);
        const PartOverlapResult po = part_overlap(seg.face_segment, pieces, face_areas(mesh));
        if (po.parts > 0) {
          s.part_iou_labels = po.mean_iou;
          s.part_recall_labels = po.recall;
          s.part_merged_labels = po.merged;
          s.part_split_labels = po.split;
        }
      } else {
        s.rand_index_error_labels = -1.0;
      }
      scores[i] = std::move(s);
    } catch (const std::exception& e) {
      errors[i] = files[i].string() + ": " + e.what();
    }
    if (progress) progress(++done, files.size());
  });

  SegmentationEvalResult r;
  struct Acc {
    double ri = 0, ril = 0, piou = 0, prec = 0, pmerged = 0, psplit = 0, segs = 0;
    int n_ri = 0, n_ril = 0, n_part = 0, n = 0;
  };
  std::map<std::string, Acc> per_class;
  Acc all;
  double human_segs = 0, secs = 0, wall = 0, asecs = 0, ri_nodes = 0;
  int shells = 0, split_shells = 0, n_nodes = 0;
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (!scores[i]) {
      ++r.failed;
      r.errors.push_back(errors[i]);
      continue;
    }
    const SegmentationModelScore& s = *scores[i];
    for (Acc* a : {&all, &per_class[s.class_name]}) {
      ++a->n;
      a->segs += s.segments;
      if (s.rand_index_error >= 0) {
        a->ri += s.rand_index_error;
        ++a->n_ri;
      }
      if (s.rand_index_error_labels >= 0) {
        a->ril += s.rand_index_error_labels;
        ++a->n_ril;
      }
      if (s.part_iou_labels >= 0) {
        a->piou += s.part_iou_labels;
        a->prec += s.part_recall_labels;
        a->pmerged += s.part_merged_labels;
        a->psplit += s.part_split_labels;
        ++a->n_part;
      }
    }
    human_segs += s.human_segments;
    shells += s.shells;
    split_shells += s.split_shells;
    r.multi_shell_models += s.shells >= 2;
    r.shell_part_models += s.shell_parts;
    if (s.rand_index_error_nodes >= 0) {
      ri_nodes += s.rand_index_error_nodes;
      ++n_nodes;
    }
    secs += s.seconds;
    wall += s.wall_seconds;
    asecs += s.analysis_seconds;
    r.max_seconds = std::max(r.max_seconds, s.seconds);
    r.models.push_back(s);
  }
  r.count = all.n;
  if (all.n > 0) {
    r.segments_per_model = all.segs / all.n;
    r.human_segments_per_model = human_segs / all.n;
    r.seconds_per_model = secs / all.n;
    r.wall_seconds_per_model = wall / all.n;
    r.analysis_seconds_per_model = asecs / all.n;
  }
  r.split_shell_share = shells ? static_cast<double>(split_shells) / shells : 0.0;
  r.rand_index_error_nodes = n_nodes ? ri_nodes / n_nodes : -1.0;
  r.multi_node_models = n_nodes;
  r.rand_index_error = all.n_ri ? all.ri / all.n_ri : 0.0;
  r.rand_index_error_labels = all.n_ril ? all.ril / all.n_ril : 0.0;
  r.part_iou_labels = all.n_part ? all.piou / all.n_part : 0.0;
  r.part_recall_labels = all.n_part ? all.prec / all.n_part : 0.0;
  r.part_merged_labels = all.n_part ? all.pmerged / all.n_part : 0.0;
  r.part_split_labels = all.n_part ? all.psplit / all.n_part : 0.0;
  r.per_class = nlohmann::json::object();
  for (const auto& [cls, a] : per_class) {
    nlohmann::json& c = r.per_class[cls];
    c = {{"rand_index_error", a.n_ri ? a.ri / a.n_ri : 0.0},
         {"rand_index_error_labels", a.n_ril ? a.ril / a.n_ril : 0.0},
         {"segments", a.n ? a.segs / a.n : 0.0},
         {"count", a.n}};
    const double n = a.n_part ? a.n_part : 1.0;  // sums are 0 when no model had parts
    put_part_overlap(c, a.piou / n, a.prec / n, a.pmerged / n, a.psplit / n);
  }
  return r;
}

nlohmann::json to_json(const SegmentationEvalResult& r, bool per_model) {
  nlohmann::json j = {{"rand_index_error", r.rand_index_error},
                      {"rand_index_error_labels", r.rand_index_error_labels},
                      {"segments_per_model", r.segments_per_model},
                      {"human_segments_per_model", r.human_segments_per_model},
                      {"seconds_per_model", r.seconds_per_model},
                      {"max_seconds", r.max_seconds},
                      {"wall_seconds_per_model", r.wall_seconds_per_model},
                      {"analysis_seconds_per_model", r.analysis_seconds_per_model},
                      {"split_shell_share", r.split_shell_share},
                      {"multi_shell_models", r.multi_shell_models},
                      {"shell_part_models", r.shell_part_models},
                      {"rand_index_error_nodes", r.rand_index_error_nodes},
                      {"multi_node_models", r.multi_node_models},
                      {"count", r.count},
                      {"failed", r.failed},
                      {"per_class", r.per_class}};
  put_part_overlap(j, r.part_iou_labels, r.part_recall_labels, r.part_merged_labels, r.part_split_labels);
  if (!r.errors.empty()) j["errors"] = r.errors;
  if (per_model) {
    nlohmann::json m = nlohmann::json::array();
    for (const auto& s : r.models) {
      m.push_back({{"path", s.path},
                   {"class", s.class_name},
                   {"faces", s.faces},
                   {"segments", s.segments},
                   {"human_segments", s.human_segments},
                   {"rand_index_error", s.rand_index_error},
                   {"rand_index_error_labels", s.rand_index_error_labels},
                   {"shells", s.shells},
                   {"split_shells", s.split_shells},
                   {"shell_parts", s.shell_parts},
                   {"rand_index_error_nodes", s.rand_index_error_nodes},
                   {"seconds", s.seconds}});
      put_part_overlap(m.back(), s.part_iou_labels, s.part_recall_labels, s.part_merged_labels, s.part_split_labels);
    }
    j["models"] = m;
  }
  return j;
}

}  // namespace inspire
