// The sample graph: mutual k-nearest neighbours in (x, y, z, c * SDF).
#include "segmentation/sample_graph.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>

#include "core/error.h"

namespace inspire {
namespace {

// Two parallel sheets of random points, z = 0 and z = gap, each with its own SDF.
SampleSet two_sheets(int per_sheet, float gap, float sdf_a, float sdf_b, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  SampleSet s;
  const int n = 2 * per_sheet;
  s.P.resize(n, 3);
  s.N.resize(n, 3);
  s.face.assign(static_cast<std::size_t>(n), 0);
  s.sdf.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const bool b = i >= per_sheet;
    s.P.row(i) = Vec3(u(rng), u(rng), b ? gap : 0.0f);
    s.N.row(i) = Vec3(0, 0, b ? 1.0f : -1.0f);
    s.sdf[static_cast<std::size_t>(i)] = b ? sdf_b : sdf_a;
  }
  return s;
}

TEST(SampleGraph, EdgesAreMutualNeighboursListedOnce) {
  const SampleSet s = two_sheets(300, 0.5f, 0.1f, 0.1f, 3);
  SampleGraphOptions o;
  o.k = 10;
  o.min_degree = 0;
  const SampleGraph g = build_sample_graph(s, o);
  ASSERT_EQ(g.num_nodes, s.size());
  ASSERT_EQ(static_cast<int>(g.offset.size()), s.size() + 1);
  std::set<std::pair<int, int>> seen;
  for (const auto& e : g.edges) {
    EXPECT_LT(e.a, e.b);
    EXPECT_TRUE(seen.insert({e.a, e.b}).second) << "duplicate edge";
    EXPECT_GE(e.feature_dist, e.spatial_dist - 1e-6f);
  }
  // Mutual k-NN: brute force over all pairs.
  const int n = s.size();
  auto knn = [&](int i) {
    std::vector<std::pair<float, int>> d;
    for (int j = 0; j < n; ++j)
      if (j != i) d.push_back({(s.P.row(i) - s.P.row(j)).squaredNorm(), j});
    std::partial_sort(d.begin(), d.begin() + o.k, d.end());
    std::set<int> out;
    for (int t = 0; t < o.k; ++t) out.insert(d[static_cast<std::size_t>(t)].second);
    return out;
  };
  std::vector<std::set<int>> nn(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) nn[static_cast<std::size_t>(i)] = knn(i);
  int expected = 0;
  for (int i = 0; i < n; ++i)
    for (int j : nn[static_cast<std::size_t>(i)])
      if (i < j && nn[static_cast<std::size_t>(j)].count(i)) {
        ++expected;
        EXPECT_TRUE(seen.count({i, j})) << i << " " << j;
      }
  EXPECT_EQ(static_cast<int>(g.edges.size()), expected);
  // CSR adjacency agrees with the edge list.
  int total = 0;
  for (int i = 0; i < n; ++i) {
    total += g.degree(i);
    for (int e = g.offset[static_cast<std::size_t>(i)]; e < g.offset[static_cast<std::size_t>(i) + 1]; ++e) {
      const auto& ed = g.edges[static_cast<std::size_t>(g.adj_edge[static_cast<std::size_t>(e)])];
      EXPECT_TRUE((ed.a == i && ed.b == g.adj[static_cast<std::size_t>(e)]) || (ed.b == i && ed.a == g.adj[static_cast<std::size_t>(e)]));
    }
  }
  EXPECT_EQ(total, 2 * static_cast<int>(g.edges.size()));
}

TEST(SampleGraph, SdfCoordinateSeparatesCoincidentSheetsOfDifferentThickness) {
  // The sheets lie on top of each other (gap 0): only the SDF coordinate tells them apart.
  const SampleSet s = two_sheets(400, 0.0f, 0.05f, 0.6f, 5);
  const int per = 400;
  auto crossing = [&](const SampleGraph& g) {
    int c = 0;
    for (const auto& e : g.edges) c += (e.a < per) != (e.b < per);
    return c;
  };
  SampleGraphOptions with, without;
  with.k = without.k = 20;
  with.sdf_weight = 1.0f;
  without.sdf_weight = 0.0f;
  EXPECT_EQ(crossing(build_sample_graph(s, with)), 0);
  EXPECT_GT(crossing(build_sample_graph(s, without)), 100);
  int count = 0;
  const SampleGraph g = build_sample_graph(s, with);
  label_components(g, std::vector<int>(static_cast<std::size_t>(s.size()), 0), &count);
  EXPECT_EQ(count, 2);
}

TEST(SampleGraph, NoSampleIsLeftIsolated) {
  SampleSet s = two_sheets(200, 0.2f, 0.1f, 0.1f, 8);
  // An outlier far away from everything.
  s.P.row(0) = Vec3(5, 5, 5);
  SampleGraphOptions o;
  o.k = 8;
  const SampleGraph g = build_sample_graph(s, o);
  for (int i = 0; i < s.size(); ++i) EXPECT_GE(g.degree(i), 1) << i;
}

TEST(SampleGraph, DuplicatesTinyInputsAndBadArguments) {
  SampleSet s;
  s.P = MatX3f::Zero(5, 3);  // five coincident samples
  s.face.assign(5, 0);
  const SampleGraph g = build_sample_graph(s);
  EXPECT_EQ(g.num_nodes, 5);
  for (const auto& e : g.edges) EXPECT_EQ(e.spatial_dist, 0.0f);
  EXPECT_EQ(build_sample_graph(SampleSet()).num_nodes, 0);
  SampleSet one;
  one.P = MatX3f::Zero(1, 3);
  one.face.assign(1, 0);
  EXPECT_TRUE(build_sample_graph(one).edges.empty());
  SampleGraphOptions bad;
  bad.k = 0;
  EXPECT_THROW(build_sample_graph(s, bad), InputError);
  s.sdf = {0.1f, 0.2f};
  EXPECT_THROW(build_sample_graph(s), InputError);
}

TEST(SampleGraph, LabelComponentsAndCompactLabels) {
  // A path 0-1-2-3-4 with labels a a b a a: three components.
  const SampleGraph g = graph_from_edges(5, {{0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 4}, {7, 1}});
  EXPECT_EQ(g.edges.size(), 4u);  // self loop and out-of-range edge dropped
  int count = 0;
  const std::vector<int> c = label_components(g, {5, 5, 9, 5, 5}, &count);
  EXPECT_EQ(count, 3);
  EXPECT_EQ(c[0], c[1]);
  EXPECT_NE(c[1], c[3]);
  EXPECT_EQ(c[3], c[4]);
  std::vector<int> l = {7, -3, 7, 100};
  EXPECT_EQ(compact_labels(l), 3);
  EXPECT_EQ(l, (std::vector<int>{0, 1, 0, 2}));
}

}  // namespace
}  // namespace inspire
