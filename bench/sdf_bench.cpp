// Shape diameter function benchmarks: BVH build, ray batch modes, and the full SDF of 3000
// samples x 30 rays on real models of the labeled PSB, on ONE core (TBB limited to 1 thread).
//
// Models: bench::lpsb_dir ($INSPIRE_LPSB_DIR, else <build>/data/lpsb) (Armadillo/281.off, 50.5k faces;
// Cup/21.off, 30.4k faces; Chair/101.off, 17.0k faces). Run:
//   build-x/sdf_bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include "descriptors/shape_diameter.h"
#include "geometry/normalize.h"
#include "geometry/ray_scene.h"
#include "io/load_mesh.h"
#include "sampling/sample_surface.h"
#include "bench_util.h"

#include <Eigen/Geometry>


namespace fs = std::filesystem;
using namespace inspire;

namespace {

const char* kModels[] = {"Armadillo/281.off", "Cup/21.off", "Chair/101.off"};

struct Model {
  Mesh mesh;
  SampleSet samples;
  std::unique_ptr<RayScene> scene;
};

// Loaded once per model (unit cube, 3000 samples, seed 1).
Model* model(int i) {
  static std::map<int, std::unique_ptr<Model>> cache;
  auto& m = cache[i];
  if (!m) {
    const auto dir = bench::lpsb_dir();
    if (!dir) return nullptr;
    const fs::path p = *dir / kModels[i];
    if (!fs::exists(p)) return nullptr;
    m = std::make_unique<Model>();
    m->mesh = load_mesh(p).mesh;
    normalize_to_unit_cube(m->mesh);
    m->samples = sample_surface(m->mesh, {.count = 3000, .seed = 1});
    m->scene = std::make_unique<RayScene>(m->mesh);
  }
  return m.get();
}

bool setup(benchmark::State& state, Model*& m) {
  m = model(static_cast<int>(state.range(0)));
  if (!m) {
    state.SkipWithError("model not found; set INSPIRE_LPSB_DIR");
    return false;
  }
  state.SetLabel(std::string(kModels[state.range(0)]) + " " + std::to_string(m->mesh.num_faces()) + " faces");
  return true;
}

void BM_SceneBuild(benchmark::State& state) {
  Model* m;
  if (!setup(state, m)) return;
  for (auto _ : state) {
    RayScene s(m->mesh);
    benchmark::DoNotOptimize(s.num_faces());
  }
}

// Full SDF of 3000 samples (scene prebuilt), default options.
void BM_ShapeDiameter(benchmark::State& state) {
  Model* m;
  if (!setup(state, m)) return;
  ShapeDiameterOptions o;
  ShapeDiameterResult r;
  for (auto _ : state) {
    SampleSet s = m->samples;
    r = compute_shape_diameter(m->mesh, *m->scene, s, o);
    benchmark::DoNotOptimize(s.sdf.data());
  }
  state.counters["undecided"] = r.undecided;
  state.counters["filled"] = r.filled;
  state.counters["agreement"] = r.orientation_agreement;
  state.counters["samples/s"] = benchmark::Counter(3000.0 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// Variants: arg1 = 0 default; 1 hit rule kFirstHit; 2 parity_rays 1; 3 parity_rays 0 (both cones
// always); 4 smoothing over 12 neighbours; 5 stream cones; 6 packet cones.
void BM_ShapeDiameterVariant(benchmark::State& state) {
  Model* m;
  if (!setup(state, m)) return;
  ShapeDiameterOptions o;
  switch (state.range(1)) {
    case 1: o.hit_rule = SdfHitRule::kFirstHit; break;
    case 2: o.parity_rays = 1; break;
    case 3: o.parity_rays = 0; break;
    case 4: o.smooth_neighbors = 12; break;
    case 5: o.batch_mode = RayBatchMode::kStream; break;
    case 6: o.batch_mode = RayBatchMode::kPacket16; break;
    default: break;
  }
  for (auto _ : state) {
    SampleSet s = m->samples;
    benchmark::DoNotOptimize(compute_shape_diameter(m->mesh, *m->scene, s, o).raw.data());
  }
}

// 90k rays = 3000 SDF cones of 30 (inward side), traced in batches of 30 with each mode.
void BM_ConeRays(benchmark::State& state) {
  Model* m;
  if (!setup(state, m)) return;
  const auto cone = shape_diameter_cone();
  std::vector<Ray> rays(3000 * cone.size());
  for (int i = 0; i < 3000; ++i) {
    const Vec3 n = -m->samples.N.row(i).transpose();
    const Vec3 t = n.unitOrthogonal(), b = n.cross(t);
    for (size_t j = 0; j < cone.size(); ++j) {
      Ray& r = rays[static_cast<size_t>(i) * cone.size() + j];
      r.origin = m->samples.P.row(i).transpose();
      r.dir = (cone[j].dir.x() * t + cone[j].dir.y() * b + cone[j].dir.z() * n).normalized();
      r.tnear = 1e-4f;
      r.ignore_face = m->samples.face[static_cast<size_t>(i)];
    }
  }
  std::vector<RayHit> hits(rays.size());
  const auto mode = static_cast<RayBatchMode>(state.range(1));
  const size_t batch = static_cast<size_t>(state.range(2));
  for (auto _ : state) {
    for (size_t b = 0; b < rays.size(); b += batch) {
      const size_t n = std::min(batch, rays.size() - b);
      m->scene->intersect(std::span<const Ray>(rays.data() + b, n), std::span<RayHit>(hits.data() + b, n),
                          FacingFilter::kAny, mode);
    }
    benchmark::DoNotOptimize(hits.data());
  }
  state.counters["Mrays/s"] = benchmark::Counter(static_cast<double>(rays.size()) * static_cast<double>(state.iterations()) / 1e6,
                                                 benchmark::Counter::kIsRate);
}

void BM_ClosestPoint(benchmark::State& state) {
  Model* m;
  if (!setup(state, m)) return;
  for (auto _ : state)
    for (int i = 0; i < 3000; ++i) {
      const Vec3 p = m->samples.P.row(i).transpose() + 0.01f * m->samples.N.row(i).transpose();
      benchmark::DoNotOptimize(m->scene->closest_point(p).distance);
    }
  state.counters["queries/s"] = benchmark::Counter(3000.0 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_MeshDiameter(benchmark::State& state) {
  Model* m;
  if (!setup(state, m)) return;
  for (auto _ : state) benchmark::DoNotOptimize(mesh_diameter(m->mesh));
}

}  // namespace

BENCHMARK(BM_SceneBuild)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ShapeDiameter)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ShapeDiameterVariant)->ArgsProduct({{0, 1}, {0, 1, 2, 3, 4, 5, 6}})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ConeRays)
    ->ArgsProduct({{0, 1}, {static_cast<int>(RayBatchMode::kSingle), static_cast<int>(RayBatchMode::kStream),
                            static_cast<int>(RayBatchMode::kPacket16)}, {30, 3000}})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ClosestPoint)->DenseRange(0, 1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MeshDiameter)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  // Single core, as the brief's targets are stated.
  tbb::global_control one_core(tbb::global_control::max_allowed_parallelism, 1);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
