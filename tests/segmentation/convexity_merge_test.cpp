// The convexity merge (ACD half of the paper's SDF + ACD combination) and its helpers.
#include "segmentation/convexity_merge.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <map>
#include <set>

#include "descriptors/shape_diameter.h"
#include "geometry/normalize.h"
#include "sampling/sample_surface.h"
#include "synth/primitives.h"

namespace inspire {
namespace {

using synth::Affine;

struct Shape {
  Mesh mesh;
  SampleSet s;
  SampleGraph local;
};

// Samples (outward normals: synth meshes are outward) with SDF, and the short-range graph the
// pipeline uses for the merge.
Shape sampled(Mesh m, int n = 2000) {
  Shape r;
  normalize_to_unit_cube(m);
  r.mesh = m;
  SampleSurfaceOptions so;
  so.count = n;
  so.seed = 3;
  r.s = sample_surface(m, so);
  ShapeDiameterOptions sd;
  sd.parallel = false;
  compute_shape_diameter(m, r.s, sd);
  r.local = build_sample_graph(r.s, SampleGraphOptions{10, 0.0f, true, 3});
  return r;
}

std::vector<int> by_node(const Shape& sh) {
  std::vector<int> c(static_cast<std::size_t>(sh.s.size()));
  for (int i = 0; i < sh.s.size(); ++i) c[static_cast<std::size_t>(i)] = sh.mesh.face_node[static_cast<std::size_t>(sh.s.face[static_cast<std::size_t>(i)])];
  return c;
}

int distinct(const std::vector<int>& v) { return static_cast<int>(std::set<int>(v.begin(), v.end()).size()); }

// A T of two boxes: a post standing on a slab, with a concave crease all around its foot.
Mesh ell() {
  Mesh m = synth::make_box(Vec3(1.0f, 0.25f, 0.4f), 0.04f);
  synth::append(m, synth::transformed(synth::make_box(Vec3(0.2f, 0.8f, 0.2f), 0.04f), Affine::translation(Vec3(0, 0.525f, 0))));
  return m;
}

TEST(ConvexityMerge, ConcavityOfConvexAndConcaveSets) {
  const Shape sphere = sampled(synth::make_ellipsoid(Vec3(1, 1, 1), 3));
  std::vector<int> all(static_cast<std::size_t>(sphere.s.size()));
  std::iota(all.begin(), all.end(), 0);
  const double convex = cluster_concavity(sphere.s.P, all, 400, &sphere.s.N);
  const Shape l = sampled(ell());
  std::vector<int> all_l(static_cast<std::size_t>(l.s.size()));
  std::iota(all_l.begin(), all_l.end(), 0);
  const double concave = cluster_concavity(l.s.P, all_l, 400, &l.s.N);
  EXPECT_GT(concave, 0.002);
  EXPECT_LT(convex, concave / 5);
  EXPECT_EQ(cluster_concavity(l.s.P, {0, 1, 2}), 0.0);  // too few points for a hull
}

TEST(ConvexityMerge, HalvesOfAConvexShapeMergeAndATStaysTwoParts) {
  const Shape sphere = sampled(synth::make_ellipsoid(Vec3(1, 0.8f, 0.6f), 3));
  std::vector<int> halves(static_cast<std::size_t>(sphere.s.size()));
  for (int i = 0; i < sphere.s.size(); ++i) halves[static_cast<std::size_t>(i)] = sphere.s.P(i, 0) < 0.5f ? 0 : 1;
  RayScene scene(sphere.mesh);
  ConvexityMergeOptions all_the_way;
  all_the_way.min_clusters = 1;
  const ConvexityMergeResult m = convexity_merge(sphere.s, sphere.local, halves, all_the_way, &scene);
  EXPECT_EQ(m.num_clusters, 1);
  EXPECT_EQ(m.merges, 1);
  EXPECT_EQ(convexity_merge(sphere.s, sphere.local, halves, {}, &scene).num_clusters, 2);  // default floor: 2

  const Shape l = sampled(ell());
  RayScene scene_l(l.mesh);
  ConvexityMergeOptions o;
  o.min_clusters = 1;  // the floor must not be what keeps them apart
  const ConvexityMergeResult ml = convexity_merge(l.s, l.local, by_node(l), o, &scene_l);
  EXPECT_EQ(ml.num_clusters, 2);
  EXPECT_EQ(ml.merges, 0);
}

TEST(ConvexityMerge, PiecesOfACurvedTubeMergeBack) {
  // An arc-shaped tube (the paper's octopus tentacle case) cut into four pieces along its
  // length: ACD alone would keep them apart, the merge must not.
  std::vector<Vec3> path;
  std::vector<float> radii;
  for (int i = 0; i <= 40; ++i) {
    const float t = 1.6f * static_cast<float>(i) / 40.0f;
    path.push_back(Vec3(std::cos(t), std::sin(t), 0));
    radii.push_back(0.08f);
  }
  const Shape tube = sampled(synth::make_tube(path, radii));
  // Pieces by angle around the arc's centre (in unit-cube coordinates the centre moved; use
  // the order along the path: angle of the sample about the arc centre).
  const Vec3 centre = tube.s.P.colwise().minCoeff().transpose();  // arc centre ~ lower-left corner
  std::vector<int> pieces(static_cast<std::size_t>(tube.s.size()));
  for (int i = 0; i < tube.s.size(); ++i) {
    const Vec3 d = tube.s.P.row(i).transpose() - centre;
    const float a = std::atan2(d.y(), d.x());
    pieces[static_cast<std::size_t>(i)] = std::clamp(static_cast<int>(a / (1.5708f / 4.0f)), 0, 3);
  }
  ASSERT_EQ(distinct(pieces), 4);
  RayScene scene(tube.mesh);
  ConvexityMergeOptions o;
  o.min_clusters = 1;
  const ConvexityMergeResult m = convexity_merge(tube.s, tube.local, pieces, o, &scene);
  EXPECT_LE(m.num_clusters, 2);
  // The default floor keeps two clusters at least.
  EXPECT_EQ(convexity_merge(tube.s, tube.local, pieces, {}, &scene).num_clusters, std::max(2, m.num_clusters));
}

TEST(ConvexityMerge, SplitAtCreasesCutsConcaveFoldsOnly) {
  // Two 5 by 5 grids of samples joined along one row of edges; those edges fold concavely
  // (bend 0.5) or convexly (bend -0.5).
  std::vector<std::pair<int, int>> e;
  auto id = [](int g, int x, int y) { return g * 25 + y * 5 + x; };
  for (int g = 0; g < 2; ++g)
    for (int y = 0; y < 5; ++y)
      for (int x = 0; x < 5; ++x) {
        if (x + 1 < 5) e.push_back({id(g, x, y), id(g, x + 1, y)});
        if (y + 1 < 5) e.push_back({id(g, x, y), id(g, x, y + 1)});
      }
  for (int x = 0; x < 5; ++x) e.push_back({id(0, x, 4), id(1, x, 0)});
  for (float fold : {0.5f, -0.5f}) {
    SampleGraph g = graph_from_edges(50, e);
    for (auto& ed : g.edges) ed.bend = (ed.a < 25) != (ed.b < 25) ? fold : 0.0f;
    const std::vector<int> split = split_at_creases(g, std::vector<int>(50, 0), 0.08f, 3);
    EXPECT_EQ(distinct(split), fold > 0 ? 2 : 1) << "fold " << fold;
    if (fold > 0) {
      for (int i = 0; i < 25; ++i) EXPECT_EQ(split[static_cast<std::size_t>(i)], split[0]);
      for (int i = 25; i < 50; ++i) EXPECT_EQ(split[static_cast<std::size_t>(i)], split[25]);
    }
  }
  // A sphere has no crease: one piece.
  const Shape sphere = sampled(synth::make_ellipsoid(Vec3(1, 1, 1), 3));
  EXPECT_EQ(distinct(split_at_creases(sphere.local, std::vector<int>(static_cast<std::size_t>(sphere.s.size()), 0), 0.08f, 8)), 1);
}

TEST(ConvexityMerge, AbsorbSmallClusters) {
  // Path 0..9: labels 0 0 0 0 1 2 2 2 2 2 -> the singleton joins a neighbour.
  const SampleGraph g = graph_from_edges(10, {{0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 5}, {5, 6}, {6, 7}, {7, 8}, {8, 9}});
  std::vector<int> l = {0, 0, 0, 0, 1, 2, 2, 2, 2, 2};
  EXPECT_EQ(absorb_small_clusters(g, l, 2), 2);
  EXPECT_TRUE(l[4] == l[3] || l[4] == l[5]);
  // An isolated small cluster has no neighbour and stays.
  const SampleGraph g2 = graph_from_edges(4, {{0, 1}, {1, 2}});
  std::vector<int> l2 = {0, 0, 0, 1};
  EXPECT_EQ(absorb_small_clusters(g2, l2, 2), 2);
}

TEST(ConvexityMerge, BranchSplitCutsProtrusions) {
  // A "Y" of three thin tubes of one thickness: neither SDF nor creases separate them.
  const std::vector<Vec3> dirs = {Vec3(1, 0, 0), Vec3(-0.5f, 0.866f, 0), Vec3(-0.5f, -0.866f, 0)};
  Mesh y;
  for (const Vec3& d : dirs) synth::append(y, synth::make_tube({Vec3(0, 0, 0), d}, {0.06f, 0.06f}));
  const Shape sh = sampled(y);
  const std::vector<int> one(static_cast<std::size_t>(sh.s.size()), 0);
  const std::vector<int> b = split_branches(sh.local, one, 0.1f, 8);
  EXPECT_GE(distinct(b), 2);
  EXPECT_EQ(distinct(split_branches(sh.local, one, 10.0f, 8)), 1);  // nothing that persistent
}

TEST(ConvexityMerge, EmptyAndSingleCluster) {
  const ConvexityMergeResult e = convexity_merge(SampleSet(), SampleGraph{}, {});
  EXPECT_EQ(e.num_clusters, 0);
  const Shape sphere = sampled(synth::make_ellipsoid(Vec3(1, 1, 1), 2), 300);
  const ConvexityMergeResult one = convexity_merge(sphere.s, sphere.local, std::vector<int>(300, 4));
  EXPECT_EQ(one.num_clusters, 1);
  for (int c : one.cluster) EXPECT_EQ(c, 0);
}

}  // namespace
}  // namespace inspire
