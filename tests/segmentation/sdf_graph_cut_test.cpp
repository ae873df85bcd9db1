// SDF levels (1-D Gaussian mixture) and the graph cut over the sample graph.
#include "segmentation/sdf_graph_cut.h"

#include <gtest/gtest.h>

#include <random>

namespace inspire {
namespace {

TEST(Gmm1d, RecoversTwoSeparatedModes) {
  std::mt19937 rng(2);
  std::normal_distribution<float> a(0.2f, 0.02f), b(0.7f, 0.03f);
  std::vector<float> x;
  for (int i = 0; i < 600; ++i) x.push_back(a(rng));
  for (int i = 0; i < 300; ++i) x.push_back(b(rng));
  const Gmm1d g = fit_gmm_1d(x, 2);
  ASSERT_EQ(g.mean.size(), 2u);
  EXPECT_NEAR(g.mean[0], 0.2, 0.02);  // sorted by mean
  EXPECT_NEAR(g.mean[1], 0.7, 0.02);
  EXPECT_NEAR(g.weight[0], 2.0 / 3.0, 0.05);
  const auto p = g.posterior(0.2);
  EXPECT_GT(p[0], 0.99);
  EXPECT_NEAR(p[0] + p[1], 1.0, 1e-9);
}

TEST(Gmm1d, DegenerateInputs) {
  EXPECT_EQ(fit_gmm_1d({}, 5).mean.size(), 1u);
  const Gmm1d g = fit_gmm_1d({0.3f, 0.3f, 0.3f}, 5);  // one distinct value: one component
  EXPECT_EQ(g.mean.size(), 1u);
  for (double v : g.var) EXPECT_GT(v, 0);
}

TEST(NormalizeSdf, MapsToUnitRangeMonotonically) {
  std::vector<float> s;
  for (int i = 0; i < 200; ++i) s.push_back(0.01f * static_cast<float>(i));
  s.push_back(std::nanf(""));
  const std::vector<float> n = normalize_sdf(s, 4.0f);
  ASSERT_EQ(n.size(), s.size());
  for (std::size_t i = 0; i + 2 < n.size(); ++i) EXPECT_LE(n[i], n[i + 1]);
  for (float v : n) {
    EXPECT_GE(v, 0.0f);
    EXPECT_LE(v, 1.0f);
  }
  EXPECT_EQ(n.back(), 0.0f);
  EXPECT_EQ(n.front(), 0.0f);
  EXPECT_EQ(n[n.size() - 2], 1.0f);
}

// A line of samples: thin (SDF 0.05) on the left half, thick (0.5) on the right, with noise.
SampleSet line(int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  SampleSet s;
  s.P.resize(n, 3);
  s.face.assign(static_cast<std::size_t>(n), 0);
  for (int i = 0; i < n; ++i) {
    s.P.row(i) = Vec3(static_cast<float>(i) / n, 0, 0);
    s.sdf.push_back((i < n / 2 ? 0.05f : 0.5f) + noise(rng));
  }
  return s;
}

TEST(SdfGraphCut, SplitsAThicknessStepIntoTwoClusters) {
  const SampleSet s = line(400, 4);
  std::vector<std::pair<int, int>> e;
  for (int i = 0; i + 1 < s.size(); ++i) e.push_back({i, i + 1});
  const SampleGraph g = graph_from_edges(s.size(), e, &s.P);
  SdfGraphCutOptions o;
  o.levels = 3;
  const SdfGraphCutResult r = sdf_graph_cut(s, g, o);
  EXPECT_EQ(r.num_clusters, 2);
  EXPECT_NE(r.cluster[0], r.cluster[399]);
  for (int i = 0; i < 190; ++i) EXPECT_EQ(r.cluster[static_cast<std::size_t>(i)], r.cluster[0]) << i;
  for (int i = 210; i < 400; ++i) EXPECT_EQ(r.cluster[static_cast<std::size_t>(i)], r.cluster[399]) << i;
  EXPECT_LT(r.level[0], r.level[399]);  // level 0 is the thinnest
}

TEST(SdfGraphCut, MirrorPartnersGetTheSameLevel) {
  // A symmetric line whose right half is noisier: mirrored data terms give a symmetric cut.
  SampleSet s = line(400, 9);
  for (int i = 0; i < 200; ++i) s.sdf[static_cast<std::size_t>(399 - i)] = s.sdf[static_cast<std::size_t>(i)];  // thin ends
  for (int i = 150; i < 250; ++i) s.sdf[static_cast<std::size_t>(i)] = 0.5f;                                 // thick middle
  s.sdf[160] = 0.05f;  // noise on one side only
  std::vector<int> mirror(400);
  for (int i = 0; i < 400; ++i) mirror[static_cast<std::size_t>(i)] = 399 - i;
  std::vector<std::pair<int, int>> e;
  for (int i = 0; i + 1 < s.size(); ++i) e.push_back({i, i + 1});
  const SampleGraph g = graph_from_edges(s.size(), e, &s.P);
  SdfGraphCutOptions o;
  o.levels = 2;
  o.smoothness = 0.0f;  // data terms alone
  o.mirror = &mirror;
  const SdfGraphCutResult r = sdf_graph_cut(s, g, o);
  for (int i = 0; i < 400; ++i) EXPECT_EQ(r.level[static_cast<std::size_t>(i)], r.level[static_cast<std::size_t>(399 - i)]) << i;
}

TEST(SdfGraphCut, NoSdfGivesConnectedComponents) {
  SampleSet s = line(10, 1);
  s.sdf.clear();
  const SampleGraph g = graph_from_edges(10, {{0, 1}, {1, 2}, {5, 6}});
  const SdfGraphCutResult r = sdf_graph_cut(s, g);
  EXPECT_EQ(r.num_clusters, 10 - 3);
}

}  // namespace
}  // namespace inspire
