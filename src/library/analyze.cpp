#include "library/analyze.h"

#include <time.h>

#include <chrono>
#include <sstream>

#include "core/error.h"
#include "geometry/normalize.h"
#include "geometry/ray_scene.h"
#include "io/load_mesh.h"

namespace inspire {

namespace {

double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

ShapeAnalysis analyze_mesh(Mesh mesh, const AnalyzeOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = thread_cpu_seconds();
  ShapeAnalysis a;
  a.to_unit = normalize_to_unit_cube(mesh);
  a.mesh = std::move(mesh);
  a.samples = sample_surface(a.mesh, options.sampling);
  if (a.samples.size() < 2) throw InputError("the mesh has no surface area to sample (all faces degenerate)");
  ShapeDiameterOptions sdf = options.sdf;
  sdf.parallel = sdf.parallel && options.parallel;
  const RayScene scene(a.mesh);
  compute_shape_diameter(a.mesh, scene, a.samples, sdf);
  a.panorama = compute_panorama(scene, a.samples, options.panorama, options.parallel);
  D3Options d3 = options.d3;
  d3.parallel = d3.parallel && options.parallel;
  a.d3 = d3_signature(a.samples, d3, options.quantize);
  D2Options d2 = options.d2;
  d2.parallel = d2.parallel && options.parallel;
  a.d2 = d2_signature(a.samples, d2, options.quantize);
  if (options.library_stages) run_library_stages(a, options);
  a.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  a.cpu_seconds = thread_cpu_seconds() - c0;
  return a;
}

void run_library_stages(ShapeAnalysis& a, const AnalyzeOptions& options) {
  const SegmentationResult seg = segment_mesh(a.mesh, a.samples, options.segmentation);
  a.segments.face_segment = seg.face_segment;
  a.segments.sample_segment = seg.sample_segment;
  LocalSignatureOptions lo = options.local;
  if (!options.parallel) lo.threads = 1;
  LocalSignatureResult local = compute_local_signatures(a.samples, lo);
  a.local = std::move(local.signatures);
  a.local_recipe = LocalRecipe(lo, std::move(local.normal_sign));
  a.removal = removal_signatures(a.samples, a.segments.sample_segment, options.removal);
}

ShapeAnalysis analyze_file(const std::filesystem::path& path, const AnalyzeOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = thread_cpu_seconds();
  Mesh mesh = load_mesh(path).mesh;
  const double load_cpu = thread_cpu_seconds() - c0;
  const double load_wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  try {
    ShapeAnalysis a = analyze_mesh(std::move(mesh), options);
    a.cpu_seconds += load_cpu;
    a.seconds += load_wall;
    return a;
  } catch (const InputError& e) {
    throw InputError(path.string() + ": " + e.what());
  }
}

std::string analysis_fingerprint(const AnalyzeOptions& o) {
  // Every field that changes a stored value. Bump `v` when the algorithms themselves change.
  // v2: multi-channel D3 (descriptors/d3.h), kMaxPairwise distances, signature blob version 2.
  std::ostringstream s;
  s << "v2 n=" << o.sampling.count << " seed=" << o.sampling.seed << " cone=" << o.sdf.cone_angle_deg
    << " rays=" << o.sdf.rays << " norm=" << static_cast<int>(o.sdf.normalization)
    << " smooth=" << o.sdf.smooth_neighbors << " d3=" << o.d3.bins << "/" << o.d3.own_bin_mass << "/"
    << o.d3.sigma_bins << "/" << static_cast<int>(o.d3.distance_normalization) << "/" << o.d3.max_pairs << " ch=";
  for (const D3Channel& c : o.d3.channels)
    s << static_cast<int>(c.descriptor) << ":" << c.weight << ":" << c.pair_weight_exponent << ",";
  s << " chp=" << o.d3.pair_weight_floor << "/" << o.d3.log_alpha << "/" << o.d3.log_range_percentile << "/"
    << o.d3.centrality_scale << " d2=" << o.d2.bins << "/" << static_cast<int>(o.d2.distance_normalization)
    << " q=" << o.quantize.base_cap;
  return s.str();
}

std::string segmentation_fingerprint(const SegmentationOptions& o) {
  const ShellPartsOptions& sh = o.shells;
  if (!sh.enabled) return "v1";
  std::ostringstream s;
  s << "v2 shells=" << sh.min_shell_share << "/" << sh.min_coverage << "/" << sh.max_parts << "/" << sh.organic_share << "/"
    << sh.min_sdf_share << "/" << sh.node_slack;
  return s.str();
}

}  // namespace inspire
