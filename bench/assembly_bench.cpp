// Placement and gluing figures (BRIEF.md: <= 0.2 s per placement, <= 50 ms to glue a 20k-face part).
// Placement runs on LPSB models (bench::lpsb_dir: $INSPIRE_LPSB_DIR, else <build>/data/lpsb) cut
// in two, with seeded random similarity transforms; it reports the success rate (rotation <= 2
// deg, translation <= 1% of the diagonal) as a counter. Run: build/assembly_bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "assembly/glue.h"
#include "assembly/place.h"
#include "assembly/similarity.h"
#include "io/export_mesh.h"
// Header-only, shared with the assembly tests.
#include "../tests/assembly/lpsb_cut.h"
#include "bench_util.h"

namespace {
using namespace inspire;

// The first model of each class, cut at the label closest to 20% of its area.
std::vector<test::LpsbCut> lpsb_cuts() {
  std::vector<test::LpsbCut> cuts;
  const auto dir = bench::lpsb_dir();
  if (!dir) return cuts;
  for (const char* cls : {"Airplane", "Ant", "Armadillo", "Bird", "Chair", "Fish", "FourLeg", "Hand", "Human", "Teddy"})
    if (auto c = test::lpsb_cut(*dir, cls, 0.2)) cuts.push_back(std::move(*c));
  return cuts;
}

void BM_PlaceLpsb(benchmark::State& state) {
  static const std::vector<test::LpsbCut> cuts = lpsb_cuts();
  if (cuts.empty()) {
    state.SkipWithError("LPSB data not found (set INSPIRE_LPSB_DIR)");
    return;
  }
  std::mt19937_64 rng(7);
  std::normal_distribution<float> g(0, 1);
  std::uniform_real_distribution<float> u(-1, 1), ls(std::log(0.5f), std::log(2.0f));
  long long trials = 0, ok = 0, k = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const test::LpsbCut& c = cuts[static_cast<std::size_t>(k++ % static_cast<long long>(cuts.size()))];
    Eigen::Quaternionf q(g(rng), g(rng), g(rng), g(rng));
    q.normalize();
    const Eigen::Matrix4f G = similarity_matrix(q.toRotationMatrix(), std::exp(ls(rng)), Vec3(u(rng), u(rng), u(rng)) * c.diag);
    Mesh source = c.model;
    transform_mesh(source, G);
    PlacementOptions po;
    po.seed = static_cast<std::uint64_t>(k);
    state.ResumeTiming();
    const PlacementResult r = place_suggestion(c.query, source, c.part_faces, po);
    state.PauseTiming();
    const Eigen::Matrix4f truth = G.inverse();
    const float rot = rotation_angle_deg(decompose_similarity(truth).rotation, decompose_similarity(r.transform).rotation);
    const Mesh tp = transformed_part(source, c.part_faces, truth);
    const float tr = (r.part.V.colwise().mean() - tp.V.colwise().mean()).norm() / c.diag;
    ++trials;
    ok += rot <= 2.0f && tr <= 0.01f;
    state.ResumeTiming();
  }
  state.counters["success_rate"] = trials ? static_cast<double>(ok) / static_cast<double>(trials) : 0.0;
  state.counters["trials"] = static_cast<double>(trials);
}
BENCHMARK(BM_PlaceLpsb)->Iterations(50)->Unit(benchmark::kMillisecond);

void BM_Glue20kFacePart(benchmark::State& state) {
  const Mesh query = test::make_sphere({0, 0, 0}, 1.0f, 5);      // 20480 faces
  const Mesh part = test::make_sphere({0, 0, 1.42f}, 0.4f, 5);   // 20480 faces, 0.02 above the query
  const GlueTarget target(query);
  GlueResult r;
  for (auto _ : state) {
    r = target.glue(part);
    benchmark::DoNotOptimize(r.moved_vertices);
  }
  state.counters["part_faces"] = part.num_faces();
  state.counters["moved_vertices"] = r.moved_vertices;
  state.counters["gap_after_share"] = r.gap_after / target.diagonal();
}
BENCHMARK(BM_Glue20kFacePart)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
