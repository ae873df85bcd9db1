// Local signatures at index time (BRIEF.md offline step 7): compute_local_signatures on one core
// for a few real LPSB models (INSPIRE_LPSB_DIR, else <build>/data/lpsb next to this binary),
// else for a synthetic blob; 3000 samples each, SDF from the real step. Read the CPU column: the
// CPU time per model. Samples and SDF are prepared once, outside the timed loop.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "descriptors/local_signature.h"
#include "descriptors/shape_diameter.h"
#include "bench_util.h"
#include "geometry/normalize.h"
#include "io/load_mesh.h"
#include "sampling/sample_surface.h"

namespace fs = std::filesystem;
using namespace inspire;

namespace {

fs::path g_exe_dir;

std::optional<fs::path> lpsb_dir() { return inspire::bench::lpsb_dir(g_exe_dir); }

// One model of each of a few classes (fixed choice, so runs compare).
const std::vector<std::pair<std::string, std::string>> kModels = {
    {"Airplane", "61.off"}, {"Chair", "101.off"}, {"Human", "1.off"}, {"Mech", "321.off"}, {"Vase", "361.off"}};

SampleSet prepare(const fs::path& file) {
  Mesh mesh = load_mesh(file).mesh;
  normalize_to_unit_cube(mesh);
  SampleSet s = sample_surface(mesh, {});
  ShapeDiameterOptions sdo;
  sdo.parallel = false;
  compute_shape_diameter(mesh, s, sdo);
  return s;
}

SampleSet synthetic(int n) {
  std::mt19937_64 rng(1);
  std::normal_distribution<float> g(0, 1);
  SampleSet s;
  s.P.resize(n, 3);
  s.N.resize(n, 3);
  s.face.assign(static_cast<size_t>(n), 0);
  s.sdf.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    Vec3 d(g(rng), g(rng), g(rng));
    d.normalize();
    s.P.row(i) = (Vec3(0.5f, 0.5f, 0.5f) + 0.35f * d).transpose();
    s.N.row(i) = d.transpose();
    s.sdf[static_cast<size_t>(i)] = 0.2f + 0.1f * d.z();
  }
  return s;
}

void BM_LocalSignaturesPerModel(benchmark::State& st, SampleSet samples) {
  LocalSignatureOptions lo;
  lo.threads = 1;
  for (auto _ : st) benchmark::DoNotOptimize(compute_local_signatures(samples, lo));
  st.counters["samples"] = samples.size();
}

}  // namespace

int main(int argc, char** argv) {
  g_exe_dir = fs::absolute(fs::path(argv[0])).parent_path();
  const auto dir = lpsb_dir();
  int registered = 0;
  if (dir)
    for (const auto& [cls, id] : kModels) {
      const fs::path f = *dir / cls / id;
      if (!fs::exists(f)) continue;
      benchmark::RegisterBenchmark(("BM_LocalSignatures/" + cls + "/" + id).c_str(), BM_LocalSignaturesPerModel, prepare(f))
          ->Unit(benchmark::kMillisecond);
      ++registered;
    }
  if (registered == 0)
    benchmark::RegisterBenchmark("BM_LocalSignatures/synthetic", BM_LocalSignaturesPerModel, synthetic(3000))
        ->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
