// Placement and gluing figures (BRIEF.md: <= 0.2 s per placement, <= 50 ms to glue a 20k-face part).
// Placement runs on LPSB models (INSPIRE_LPSB, default build/data/lpsb) cut in two, with seeded
// random similarity transforms; it reports the success rate (rotation <= 2 deg, translation <= 1%
// of the diagonal) as a counter. Run: build/assembly_bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <random>

#include "assembly/glue.h"
#include "assembly/place.h"
#include "assembly/similarity.h"
#include "io/export_mesh.h"
// Header-only, shared with the assembly tests (this target does not link inspire_test_util, so
// test::make_sphere is not available here; icosphere() below stays).
#include "../tests/assembly/lpsb_cut.h"

namespace {
namespace fs = std::filesystem;
using namespace inspire;

Mesh icosphere(const Vec3& c, float r, int subdiv) {
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  std::vector<Vec3> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                         {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int s = 0; s < subdiv; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[static_cast<std::size_t>(a)] + v[static_cast<std::size_t>(b)]).normalized());
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> nf;
    for (auto& tri : f) {
      const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), cc = midpoint(tri[2], tri[0]);
      nf.push_back({tri[0], a, cc});
      nf.push_back({tri[1], b, a});
      nf.push_back({tri[2], cc, b});
      nf.push_back({a, b, cc});
    }
    f.swap(nf);
  }
  Mesh m;
  m.V.resize(static_cast<Eigen::Index>(v.size()), 3);
  for (std::size_t i = 0; i < v.size(); ++i) m.V.row(static_cast<Eigen::Index>(i)) = c + r * v[i];
  m.F.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (std::size_t i = 0; i < f.size(); ++i) m.F.row(static_cast<Eigen::Index>(i)) = f[i];
  m.face_node.assign(f.size(), 0);
  m.nodes = {"sphere"};
  return m;
}

// The first model of each class, cut at the label closest to 20% of its area.
std::vector<test::LpsbCut> lpsb_cuts() {
  const char* env = std::getenv("INSPIRE_LPSB");
  const fs::path dir = env ? fs::path(env) : fs::path("build/data/lpsb");
  std::vector<test::LpsbCut> cuts;
  for (const char* cls : {"Airplane", "Ant", "Armadillo", "Bird", "Chair", "Fish", "FourLeg", "Hand", "Human", "Teddy"})
    if (auto c = test::lpsb_cut(dir, cls, 0.2)) cuts.push_back(std::move(*c));
  return cuts;
}

void BM_PlaceLpsb(benchmark::State& state) {
  static const std::vector<test::LpsbCut> cuts = lpsb_cuts();
  if (cuts.empty()) {
    state.SkipWithError("LPSB data not found (set INSPIRE_LPSB)");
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
  const Mesh query = icosphere({0, 0, 0}, 1.0f, 5);      // 20480 faces
  const Mesh part = icosphere({0, 0, 1.42f}, 0.4f, 5);   // 20480 faces, 0.02 above the query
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
