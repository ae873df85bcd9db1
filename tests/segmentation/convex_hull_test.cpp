// Convex hulls (the quickhull and its Qhull fallback) and depths inside them.
#include "segmentation/convex_hull.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numeric>
#include <random>

namespace inspire {
namespace {

MatX3f cube_points(int extra, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  MatX3f p(8 + extra, 3);
  for (int i = 0; i < 8; ++i) p.row(i) = Vec3(static_cast<float>(i & 1), static_cast<float>((i >> 1) & 1), static_cast<float>((i >> 2) & 1));
  for (int i = 0; i < extra; ++i) p.row(8 + i) = Vec3(u(rng), u(rng), u(rng));
  return p;
}

std::vector<int> all(int n) {
  std::vector<int> v(static_cast<std::size_t>(n));
  std::iota(v.begin(), v.end(), 0);
  return v;
}

TEST(ConvexHull, UnitCube) {
  const MatX3f p = cube_points(50, 1);
  const ConvexHull h = convex_hull(p, all(static_cast<int>(p.rows())));
  ASSERT_TRUE(h.valid);
  EXPECT_NEAR(h.volume, 1.0, 1e-6);
  EXPECT_NEAR(h.area, 6.0, 1e-6);
  EXPECT_EQ(h.vertices.size(), 8u);  // interior points are not hull vertices
  for (int v : h.vertices) EXPECT_LT(v, 8);
  EXPECT_NEAR(h.depth(Vec3(0.5f, 0.5f, 0.5f)), 0.5, 1e-6);
  EXPECT_NEAR(h.depth(Vec3(0.1f, 0.5f, 0.5f)), 0.1, 1e-6);
  EXPECT_LT(h.depth(Vec3(2, 0.5f, 0.5f)), 0.0);
  // Facing depth: a normal towards the nearest facet (x = 0, outward -x) counts, away does not.
  EXPECT_NEAR(h.facing_depth(Vec3(0.1f, 0.5f, 0.5f), Vec3(-1, 0, 0)), 0.1, 1e-6);
  EXPECT_EQ(h.facing_depth(Vec3(0.1f, 0.5f, 0.5f), Vec3(1, 0, 0)), 0.0);
}

TEST(ConvexHull, SubsetIndicesReferToTheCallersRows) {
  const MatX3f p = cube_points(20, 2);
  std::vector<int> sub = {8, 9, 10, 11, 12, 13, 14, 15, 16, 17};
  const ConvexHull h = convex_hull(p, sub);
  ASSERT_TRUE(h.valid);
  for (int v : h.vertices) EXPECT_TRUE(v >= 8 && v <= 17);
  EXPECT_LT(h.volume, 1.0);
}

TEST(ConvexHull, DegenerateInputIsNotValid) {
  MatX3f flat(20, 3);
  for (int i = 0; i < 20; ++i) flat.row(i) = Vec3(static_cast<float>(i % 5), static_cast<float>(i / 5), 0);
  EXPECT_FALSE(convex_hull(flat, all(20)).valid);
  EXPECT_FALSE(convex_hull(flat, {0, 1, 2}).valid);
  const MatX3f same = MatX3f::Ones(10, 3);
  EXPECT_FALSE(convex_hull(same, all(10)).valid);
  MatX3f line(10, 3);
  for (int i = 0; i < 10; ++i) line.row(i) = Vec3(static_cast<float>(i), 0, 0);
  const ConvexHull h = convex_hull(line, all(10));
  EXPECT_FALSE(h.valid);
  EXPECT_EQ(h.vertices.size(), 10u);
  EXPECT_EQ(h.facing_depth(Vec3(0, 0, 0), Vec3(1, 0, 0)), 0.0);
}


// The hull's invariants on clouds with coplanar, collinear and duplicated points (a grid on a
// box's faces, duplicates, a thin slab): every input point inside or on it, every facet
// plane supported by an input point, volume and area of the box where it is one.
TEST(ConvexHull, GridsDuplicatesAndSlabsKeepTheHullInvariants) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int t = 0; t < 60; ++t) {
    const int kind = t % 3;
    const int n = 20 + 10 * t;
    MatX3f p(n, 3);
    for (int i = 0; i < n; ++i) {
      Vec3 v(u(rng), u(rng), u(rng));
      if (kind == 0) {  // grid points on the faces of [0,1]^2 x [0,0.5] (and the corners)
        v = Vec3(std::round(4 * v.x()) / 4, std::round(4 * v.y()) / 4, 0.5f * std::round(v.z()));
        if (i < 8) v = Vec3(static_cast<float>(i & 1), static_cast<float>((i >> 1) & 1), 0.5f * static_cast<float>((i >> 2) & 1));
      } else if (kind == 1) {  // duplicates
        if (i % 3 == 1) v = p.row(i - 1).transpose();
      } else {  // thin slab
        v.z() *= 1e-3f;
      }
      p.row(i) = v;
    }
    const ConvexHull h = convex_hull(p, all(n));
    ASSERT_TRUE(h.valid) << "trial " << t;
    EXPECT_GT(h.volume, 0.0);
    // Inside or on it: to ~1e-5 of the extent, ~1e-4 on thin slabs (points within the tolerance
    // of a facet are not kept, and later facets can tilt past them by a few tolerances).
    const double tol = kind == 2 ? 2e-4 : 1e-5;
    for (int i = 0; i < n; ++i) EXPECT_GE(h.depth(p.row(i).transpose()), -tol) << "trial " << t << " point " << i;
    for (const auto& pl : h.planes) {
      double closest = 1e30;
      for (int i = 0; i < n; ++i) closest = std::min(closest, std::abs(pl.head<3>().dot(p.row(i).transpose().cast<double>()) + pl[3]));
      EXPECT_LT(closest, 1e-4) << "trial " << t;
      EXPECT_NEAR(pl.head<3>().norm(), 1.0, 1e-9);
    }
    for (int v : h.vertices) EXPECT_TRUE(v >= 0 && v < n);
    if (kind == 0) {
      EXPECT_NEAR(h.volume, 0.5, 1e-6);
      EXPECT_NEAR(h.area, 4.0, 1e-6);
      EXPECT_EQ(h.vertices.size(), 8u);
    }
  }
}

// Samples of a faceted surface (an octahedron with bevelled, slightly tilted facets; many
// points coplanar to float precision, eyes next to edges of flat facets) as the segmentation
// merge sees them: the quickhull makes every hull itself (before its visibility test used the
// sign of the distance, about one in eight such sets fell back to Qhull) and agrees with Qhull.
TEST(ConvexHull, FacetedSurfaceSamplesNeedNoFallbackAndAgreeWithQhull) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  // Triangles: each octant face of an octahedron split into 4, with the centre vertex pushed out
  // a little (near-coplanar facets meeting at small angles).
  std::vector<std::array<Vec3, 3>> tris;
  for (int o = 0; o < 8; ++o) {
    const Vec3 a((o & 1) ? 1.0f : -1.0f, 0, 0), b(0, (o & 2) ? 1.0f : -1.0f, 0), c(0, 0, (o & 4) ? 0.6f : -0.6f);
    const Vec3 ab = 0.5f * (a + b), bc = 0.5f * (b + c), ca = 0.5f * (c + a);
    const Vec3 m = (a + b + c) / 3.0f * 1.02f;
    tris.push_back({a, ab, ca});
    tris.push_back({b, bc, ab});
    tris.push_back({c, ca, bc});
    tris.push_back({ab, bc, m});
    tris.push_back({bc, ca, m});
    tris.push_back({ca, ab, m});
  }
  const int n = 3000;
  MatX3f p(n, 3);
  for (int i = 0; i < n; ++i) {
    const auto& t = tris[static_cast<size_t>(i) % tris.size()];
    float r1 = u(rng), r2 = u(rng);
    if (r1 + r2 > 1) {
      r1 = 1 - r1;
      r2 = 1 - r2;
    }
    p.row(i) = (t[0] + r1 * (t[1] - t[0]) + r2 * (t[2] - t[0])).transpose();
  }
  int fallbacks = 0, hulls = 0;
  for (int trial = 0; trial < 200; ++trial) {
    // A cluster: the points within a random radius of a random sample.
    const Vec3 centre = p.row(static_cast<int>(u(rng) * (n - 1))).transpose();
    const float radius = 0.2f + 0.8f * u(rng);
    std::vector<int> sub;
    for (int i = 0; i < n; ++i)
      if ((p.row(i).transpose() - centre).norm() < radius) sub.push_back(i);
    if (sub.size() < 10) continue;
    const ConvexHull h = convex_hull(p, sub);
    const ConvexHull ref = convex_hull_qhull(p, sub);
    if (!ref.valid) continue;
    ++hulls;
    ASSERT_TRUE(h.valid) << "trial " << trial;
    fallbacks += h.from_qhull ? 1 : 0;
    EXPECT_NEAR(h.volume, ref.volume, 2e-4 * ref.volume) << "trial " << trial;
    EXPECT_NEAR(h.area, ref.area, 2e-4 * ref.area) << "trial " << trial;
    // Points within the tolerance of a facet (1e-5 of the extent, here about 2.5e-5) are not kept.
    for (int i : sub) EXPECT_GE(h.depth(p.row(i).transpose()), -1e-4) << "trial " << trial;
  }
  EXPECT_GT(hulls, 150);
  EXPECT_EQ(fallbacks, 0) << "of " << hulls << " hulls";
}

// The batch mean equals the mean of the per-point calls (hull vertices included there).
TEST(ConvexHull, MeanDepthIsTheMeanOfThePerPointDepths) {
  std::mt19937 rng(9);
  std::normal_distribution<float> g(0.0f, 1.0f);
  const MatX3f p = cube_points(300, 4);
  MatX3f normals(p.rows(), 3);
  for (int i = 0; i < p.rows(); ++i) normals.row(i) = Vec3(g(rng), g(rng), g(rng)).normalized().transpose();
  std::vector<int> hull_of, pts;
  for (int i = 0; i < p.rows(); ++i) (i % 3 == 0 ? hull_of : pts).push_back(i);
  pts.insert(pts.end(), hull_of.begin(), hull_of.begin() + 40);  // some hull vertices among them
  const ConvexHull h = convex_hull(p, hull_of);
  ASSERT_TRUE(h.valid);
  double facing = 0, plain = 0;
  for (int i : pts) {
    facing += h.facing_depth(p.row(i).transpose(), normals.row(i).transpose());
    plain += std::max(0.0, h.depth(p.row(i).transpose()));
  }
  const double n = static_cast<double>(pts.size());
  EXPECT_GT(plain / n, 0.01);
  EXPECT_GT(plain, facing);
  EXPECT_NEAR(h.mean_depth(p, &normals, pts), facing / n, 1e-12);
  EXPECT_NEAR(h.mean_depth(p, nullptr, pts), plain / n, 1e-12);
  EXPECT_EQ(h.mean_depth(p, nullptr, {}), 0.0);
  EXPECT_EQ(ConvexHull{}.mean_depth(p, nullptr, pts), 0.0);
}

}  // namespace
}  // namespace inspire
