// Segmentation benchmark on labeled models (Princeton Segmentation Benchmark layout:
// <Class>/<id>.off, <id>_seg/*.seg, <id>_labels.txt), as `inspire eval segmentation` measures it
// (same loading, normalization, sampling and SDF, default options), but single-threaded and with
// per-stage figures: Rand index error, segment count, segment_mesh thread CPU seconds (mean, max)
// and per-stage seconds. Samples with SDF are cached under --cache so that repeated runs only
// pay for the segmentation.
//
//   segmentation_bench [<data dir>, default: the unpacked LPSB data] [--cache DIR] [--per-model] [--repeat R] [--set key=value ...]
//   (keys: those of `inspire eval segmentation --set help` after "analyze.segmentation.")
//
// Prints one JSON object.
#include <optional>
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <string>
#include <vector>

#include "bench_util.h"
#include "core/error.h"
#include "descriptors/shape_diameter.h"
#include "eval/eval_tunables.h"
#include "eval/labeled_model.h"
#include "eval/rand_index.h"
#include "eval/segmentation_eval.h"
#include "geometry/normalize.h"
#include "io/load_mesh.h"
#include "sampling/sample_surface.h"
#include "segmentation/segment_mesh.h"

namespace fs = std::filesystem;
using namespace inspire;

namespace {

double thread_cpu() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

bool read_cache(const fs::path& p, SampleSet& s) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return false;
  int n = 0;
  in.read(reinterpret_cast<char*>(&n), sizeof n);
  if (!in || n <= 0) return false;
  s.P.resize(n, 3);
  s.N.resize(n, 3);
  s.face.resize(static_cast<size_t>(n));
  s.sdf.resize(static_cast<size_t>(n));
  in.read(reinterpret_cast<char*>(s.P.data()), static_cast<std::streamsize>(sizeof(float) * 3 * static_cast<size_t>(n)));
  in.read(reinterpret_cast<char*>(s.N.data()), static_cast<std::streamsize>(sizeof(float) * 3 * static_cast<size_t>(n)));
  in.read(reinterpret_cast<char*>(s.face.data()), static_cast<std::streamsize>(sizeof(int) * static_cast<size_t>(n)));
  in.read(reinterpret_cast<char*>(s.sdf.data()), static_cast<std::streamsize>(sizeof(float) * static_cast<size_t>(n)));
  return static_cast<bool>(in);
}

void write_cache(const fs::path& p, const SampleSet& s) {
  fs::create_directories(p.parent_path());
  std::ofstream out(p, std::ios::binary);
  const int n = s.size();
  out.write(reinterpret_cast<const char*>(&n), sizeof n);
  out.write(reinterpret_cast<const char*>(s.P.data()), static_cast<std::streamsize>(sizeof(float) * 3 * static_cast<size_t>(n)));
  out.write(reinterpret_cast<const char*>(s.N.data()), static_cast<std::streamsize>(sizeof(float) * 3 * static_cast<size_t>(n)));
  out.write(reinterpret_cast<const char*>(s.face.data()), static_cast<std::streamsize>(sizeof(int) * static_cast<size_t>(n)));
  out.write(reinterpret_cast<const char*>(s.sdf.data()), static_cast<std::streamsize>(sizeof(float) * static_cast<size_t>(n)));
}

}  // namespace

int main(int argc, char** argv) {
  // Without a folder (as `make bench` runs it): the unpacked LPSB data, when there is one.
  std::optional<fs::path> data;
  if (argc >= 2 && argv[1][0] != '-') data = argv[1];
  else data = inspire::bench::lpsb_dir();
  if (!data) {
    std::fprintf(stderr, "usage: %s [<data dir>] [--cache DIR] [--per-model] (no LPSB data found; skipped)\n", argv[0]);
    return 0;
  }
  // One thread, as `inspire eval segmentation -j1` runs each model.
  tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
  const fs::path dir = *data;
  fs::path cache;
  bool per_model = false;
  std::vector<std::string> sets;  // option=value overrides, for parameter studies
  int repeat = 1;                 // segment each model this many times, keep the least CPU time
  for (int i = argc >= 2 && argv[1][0] != '-' ? 2 : 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--cache" && i + 1 < argc) cache = argv[++i];
    if (a == "--per-model") per_model = true;
    if (a == "--set" && i + 1 < argc) sets.push_back(argv[++i]);
    if (a == "--repeat" && i + 1 < argc) repeat = std::max(1, std::stoi(argv[++i]));
  }
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(dir, fs::directory_options::follow_directory_symlink))
    if (e.path().extension() == ".off") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  SegmentationOptions so;
  so.transfer.parallel = false;
  Tunables tunables;  // the keys of `inspire eval segmentation --set` without "analyze.segmentation."
  add_tunables(tunables, so, "");
  try {
    tunables.set_all(sets);
  } catch (const InputError& e) {
    std::fprintf(stderr, "segmentation_bench: %s\n", e.what());
    return 2;
  }
  struct Acc {
    double ri = 0, ril = 0, segs = 0;
    int n = 0;
  };
  std::map<std::string, Acc> per_class;
  Acc all;
  double cpu_sum = 0, cpu_max = 0;
  SegmentationTimings stage_sum;
  nlohmann::json models = nlohmann::json::array();
  for (const fs::path& f : files) {
    Mesh mesh = load_mesh(f).mesh;
    const int nf = mesh.num_faces();
    const auto humans = read_human_segmentations(f, nf);
    normalize_to_unit_cube(mesh);
    SampleSet samples;
    const fs::path cp = cache.empty() ? fs::path() : cache / (f.parent_path().filename().string() + "_" + f.stem().string() + ".bin");
    if (cache.empty() || !read_cache(cp, samples)) {
      samples = sample_surface(mesh, SampleSurfaceOptions{});
      ShapeDiameterOptions sd;
      sd.parallel = false;
      compute_shape_diameter(mesh, samples, sd);
      if (!cache.empty()) write_cache(cp, samples);
    }
    double cpu = 1e30;
    SegmentationResult seg;
    for (int r = 0; r < repeat; ++r) {
      const double c0 = thread_cpu();
      seg = segment_mesh(mesh, samples, so);
      cpu = std::min(cpu, thread_cpu() - c0);
    }
    const double ri = humans.empty() ? 0.0 : rand_index_error_mean(seg.face_segment, humans);
    double ril = 0;
    if (fs::exists(labels_path_for(f)))
      ril = rand_index_error(seg.face_segment, label_pieces(mesh, read_face_labels(labels_path_for(f), nf).face_label));
    const std::string cls = f.parent_path().filename().string();
    for (Acc* a : {&all, &per_class[cls]}) {
      a->ri += ri;
      a->ril += ril;
      a->segs += seg.num_segments;
      ++a->n;
    }
    cpu_sum += cpu;
    cpu_max = std::max(cpu_max, cpu);
    const auto& t = seg.timings;
    stage_sum.face_graph += t.face_graph;
    stage_sum.sample_graph += t.sample_graph;
    stage_sum.symmetry += t.symmetry;
    stage_sum.graph_cut += t.graph_cut;
    stage_sum.merge += t.merge;
    stage_sum.transfer += t.transfer;
    stage_sum.total += t.total;
    if (per_model)
      models.push_back({{"path", f.string()}, {"faces", nf}, {"segments", seg.num_segments}, {"rand_index_error", ri},
                        {"rand_index_error_labels", ril}, {"cpu", cpu}, {"cut", t.graph_cut}, {"merge", t.merge},
                        {"transfer", t.transfer}, {"clusters_after_cut", seg.clusters_after_cut},
                        {"clusters_after_merge", seg.clusters_after_merge}});
  }
  const double n = std::max(1, all.n);
  nlohmann::json j = {{"count", all.n},
                      {"rand_index_error", all.ri / n},
                      {"rand_index_error_labels", all.ril / n},
                      {"segments_per_model", all.segs / n},
                      {"cpu_seconds_per_model", cpu_sum / n},
                      {"cpu_seconds_max", cpu_max},
                      {"stage_seconds_per_model",
                       {{"face_graph", stage_sum.face_graph / n},
                        {"sample_graph", stage_sum.sample_graph / n},
                        {"symmetry", stage_sum.symmetry / n},
                        {"graph_cut", stage_sum.graph_cut / n},
                        {"merge", stage_sum.merge / n},
                        {"transfer", stage_sum.transfer / n},
                        {"total", stage_sum.total / n}}}};
  nlohmann::json pc = nlohmann::json::object();
  for (const auto& [c, a] : per_class) pc[c] = {{"ri", a.ri / a.n}, {"ril", a.ril / a.n}, {"segs", a.segs / a.n}};
  j["per_class"] = pc;
  if (per_model) j["models"] = models;
  std::cout << j.dump(1) << "\n";
  return 0;
}
