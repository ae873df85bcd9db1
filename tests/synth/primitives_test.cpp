#include "synth/primitives.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "core/error.h"

namespace inspire::synth {
namespace {

constexpr double kPi = std::numbers::pi;

double min_face_area(const Mesh& m) {
  double lo = 1e300;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Vec3 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    lo = std::min(lo, 0.5 * static_cast<double>((b - a).cross(c - a).norm()));
  }
  return lo;
}

// Worst triangle shape: longest edge over the height onto it (1.15 for equilateral).
double max_edge_over_height(const Mesh& m) {
  double worst = 0.0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Vec3 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    const double e = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    worst = std::max(worst, e * e / static_cast<double>((b - a).cross(c - a).norm()));
  }
  return worst;
}

// Share of faces whose normal points away from `center` (1 for a convex shape around it).
double outward_share(const Mesh& m, const Vec3& center) {
  int out = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Vec3 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    const Vec3 n = (b - a).cross(c - a);
    if (n.dot((a + b + c) / 3.0f - center) > 0.0f) ++out;
  }
  return static_cast<double>(out) / static_cast<double>(m.F.rows());
}

// Closed, consistently outward, no degenerate faces, one node, face_node filled.
void expect_valid(const Mesh& m, const std::string& what) {
  SCOPED_TRACE(what);
  ASSERT_GT(m.num_faces(), 0);
  EXPECT_EQ(m.face_node.size(), static_cast<size_t>(m.num_faces()));
  EXPECT_EQ(m.nodes.size(), 1u);
  EXPECT_TRUE(m.V.allFinite());
  EXPECT_TRUE(is_closed_oriented(m));
  EXPECT_GT(signed_volume(m), 0.0);
  const double mean_area = surface_area(m) / m.num_faces();
  EXPECT_GT(min_face_area(m), 1e-5 * mean_area);
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      ASSERT_GE(m.F(f, k), 0);
      ASSERT_LT(m.F(f, k), m.num_vertices());
    }
}

TEST(Primitives, BoxIsClosedOutwardWithExactVolume) {
  const Mesh b = make_box(Vec3(2.0f, 1.0f, 0.5f), 0.25f);
  expect_valid(b, "box");
  EXPECT_NEAR(signed_volume(b), 1.0, 1e-5);
  EXPECT_NEAR(surface_area(b), 2 * (2.0 + 1.0 + 0.5), 1e-4);
  EXPECT_DOUBLE_EQ(outward_share(b, Vec3::Zero()), 1.0);
  // 8 x 4 x 2 cells: 2 * (8*4 + 4*2 + 8*2) quads, two triangles each.
  EXPECT_EQ(b.num_faces(), 2 * 2 * (32 + 8 + 16));
  EXPECT_NEAR(b.V.col(0).maxCoeff(), 1.0f, 1e-6f);
  EXPECT_NEAR(b.V.col(2).minCoeff(), -0.25f, 1e-6f);
}

TEST(Primitives, SuperellipsoidSpansEllipsoidToRoundedBox) {
  const Vec3 half(1.0f, 0.5f, 2.0f);
  const Mesh e = make_superellipsoid(half, 2.0f, 24);
  const Mesh r = make_superellipsoid(half, 8.0f, 24);
  expect_valid(e, "superellipsoid p=2");
  expect_valid(r, "superellipsoid p=8");
  const double box = 8.0 * 1.0 * 0.5 * 2.0, ell = 4.0 / 3.0 * kPi * 1.0 * 0.5 * 2.0;
  EXPECT_NEAR(signed_volume(e), ell, 0.03 * ell);
  EXPECT_GT(signed_volume(r), 0.85 * box);
  EXPECT_LT(signed_volume(r), box);
  EXPECT_DOUBLE_EQ(outward_share(e, Vec3::Zero()), 1.0);
  EXPECT_NEAR(e.V.col(2).maxCoeff(), 2.0f, 1e-4f);
}

TEST(Primitives, EllipsoidVolumeAndFaceCount) {
  const Mesh e = make_ellipsoid(Vec3(1.0f, 2.0f, 0.5f), 3);
  expect_valid(e, "ellipsoid");
  EXPECT_EQ(e.num_faces(), 20 * 64);
  const double v = 4.0 / 3.0 * kPi * 1.0 * 2.0 * 0.5;
  EXPECT_NEAR(signed_volume(e), v, 0.03 * v);
  EXPECT_DOUBLE_EQ(outward_share(e, Vec3::Zero()), 1.0);
}

TEST(Primitives, FrustumAndCylinderVolumes) {
  const Mesh c = make_cylinder(0.5f, 2.0f, 32);
  expect_valid(c, "cylinder");
  const double vc = kPi * 0.25 * 2.0;
  EXPECT_NEAR(signed_volume(c), vc, 0.02 * vc);
  EXPECT_DOUBLE_EQ(outward_share(c, Vec3(0, 1, 0)), 1.0);
  EXPECT_NEAR(c.V.col(1).minCoeff(), 0.0f, 1e-6f);
  EXPECT_NEAR(c.V.col(1).maxCoeff(), 2.0f, 1e-6f);

  const Mesh f = make_frustum(1.0f, 0.25f, 1.5f, 24);
  expect_valid(f, "frustum");
  const double vf = kPi * 1.5 / 3.0 * (1.0 + 0.25 + 0.0625);
  EXPECT_NEAR(signed_volume(f), vf, 0.03 * vf);
  EXPECT_DOUBLE_EQ(outward_share(f, Vec3(0, 0.5f, 0)), 1.0);

  // A long thin pole stays moderate in face count.
  const Mesh pole = make_cylinder(0.015f, 1.5f, 20);
  expect_valid(pole, "pole");
  EXPECT_LT(pole.num_faces(), 5000);
}

TEST(Primitives, CapsuleAndTorusVolumes) {
  const Mesh c = make_capsule(0.5f, 1.0f, 32);
  expect_valid(c, "capsule");
  const double vc = kPi * 0.25 * 1.0 + 4.0 / 3.0 * kPi * 0.125;
  EXPECT_NEAR(signed_volume(c), vc, 0.03 * vc);
  EXPECT_NEAR(c.V.col(1).minCoeff(), -0.5f, 1e-5f);
  EXPECT_NEAR(c.V.col(1).maxCoeff(), 1.5f, 1e-5f);

  const Mesh t = make_torus(1.0f, 0.25f, 48, 16);
  expect_valid(t, "torus");
  const double vt = 2.0 * kPi * kPi * 1.0 * 0.0625;
  EXPECT_NEAR(signed_volume(t), vt, 0.04 * vt);
  EXPECT_EQ(t.num_faces(), 48 * 16 * 2);
}

TEST(Primitives, LatheOpenClosedAndEitherDirection) {
  // A hollow cup: outer wall, rim, inner wall, inner floor.
  const std::vector<Vec2> cup = {{0, 0}, {1, 0}, {1, 2}, {0.9f, 2}, {0.9f, 0.1f}, {0, 0.1f}};
  const Mesh a = make_lathe(cup, 32);
  expect_valid(a, "cup lathe");
  std::vector<Vec2> reversed(cup.rbegin(), cup.rend());
  const Mesh b = make_lathe(reversed, 32);
  expect_valid(b, "reversed cup lathe");
  EXPECT_NEAR(signed_volume(a), signed_volume(b), 1e-6 * signed_volume(a));
  const double shell = kPi * (1.0 * 2.0 - 0.81 * 1.9);
  EXPECT_NEAR(signed_volume(a), shell, 0.03 * shell);

  // Endpoints off the axis get flat caps: a solid cylinder from a single side segment.
  const Mesh c = make_lathe({{0.5f, 0}, {0.5f, 1}}, 24);
  expect_valid(c, "capped lathe");
  EXPECT_NEAR(signed_volume(c), kPi * 0.25, 0.03 * kPi * 0.25);

  // Closed loop: a thin-walled shade (genus 1).
  const Mesh s = make_lathe({{1, 0}, {0.6f, 1}, {0.59f, 1}, {0.99f, 0}}, 32, true);
  expect_valid(s, "shade lathe");
  EXPECT_LT(signed_volume(s), 0.1);
}

TEST(Primitives, LoftOfAirfoilIsClosedAndThin) {
  const auto foil = airfoil_section(0.12f, 32);
  ASSERT_GE(foil.size(), 32u);
  float tmax = 0.0f;
  for (const auto& p : foil) {
    EXPECT_GE(p.x(), 0.0f);
    EXPECT_LE(p.x(), 1.0f);
    tmax = std::max(tmax, 2.0f * std::abs(p.y()));
  }
  EXPECT_NEAR(tmax, 0.12f, 0.015f);
  std::vector<std::vector<Vec3>> rings;
  for (int k = 0; k <= 6; ++k) {
    const float x = 0.5f * static_cast<float>(k), c = 2.0f - 0.2f * static_cast<float>(k);
    std::vector<Vec3> ring;
    for (const auto& p : foil) ring.emplace_back(x, p.y() * c, -p.x() * c - 0.3f * x);
    rings.push_back(std::move(ring));
  }
  const Mesh wing = make_loft(rings);
  expect_valid(wing, "wing loft");
  // Reversing the ring order (and so the winding relative to the sweep) still gives outward faces.
  std::vector<std::vector<Vec3>> back(rings.rbegin(), rings.rend());
  expect_valid(make_loft(back), "reversed wing loft");
  // Strip caps pair the upper and lower surfaces: same volume, no long slivers at the tips.
  const Mesh strip = make_loft(rings, LoftCaps::kStrip);
  expect_valid(strip, "strip-capped wing loft");
  expect_valid(make_loft(back, LoftCaps::kStrip), "reversed strip-capped wing loft");
  EXPECT_NEAR(signed_volume(strip), signed_volume(wing), 0.01 * signed_volume(wing));
  EXPECT_LT(max_edge_over_height(strip), 40.0);
  EXPECT_GT(max_edge_over_height(wing), max_edge_over_height(strip));
}

TEST(Primitives, TubesFlatAndRoundCaps) {
  const auto path = bezier(Vec3(0, 0, 0), Vec3(0, 1, 0), Vec3(1, 2, 0), Vec3(2, 2, 0.5f), 24);
  std::vector<float> radii;
  for (size_t i = 0; i < path.size(); ++i) radii.push_back(0.2f - 0.15f * static_cast<float>(i) / 23.0f);
  TubeOptions o;
  const Mesh flat = make_tube(path, radii, o);
  expect_valid(flat, "flat tube");
  o.round_caps = true;
  o.aspect = 1.5f;
  const Mesh round = make_tube(path, radii, o);
  expect_valid(round, "round elliptic tube");
  EXPECT_GT(signed_volume(round), signed_volume(flat));

  // A straight tube is a cylinder.
  const Mesh straight = make_tube({Vec3(0, 0, 0), Vec3(0, 0, 1), Vec3(0, 0, 2)}, {0.5f, 0.5f, 0.5f}, TubeOptions{});
  expect_valid(straight, "straight tube");
  EXPECT_NEAR(signed_volume(straight), kPi * 0.25 * 2.0, 0.03 * kPi * 0.5);
}

TEST(Primitives, TransformsKeepOrientation) {
  const Mesh b = make_box(Vec3(1, 2, 3), 0.5f);
  const double v = signed_volume(b);
  const Mesh mirrored = mirrored_x(transformed(b, Affine::translation(Vec3(2, 0, 0))));
  expect_valid(mirrored, "mirrored box");
  EXPECT_NEAR(signed_volume(mirrored), v, 1e-4);
  EXPECT_NEAR(mirrored.V.col(0).maxCoeff(), -1.5f, 1e-5f);

  const Affine a = Affine::translation(Vec3(1, 2, 3)) * Affine::rotation(Vec3(1, 1, 0), 0.7f) * Affine::scaling(2.0f);
  const Mesh t = transformed(b, a);
  expect_valid(t, "rotated scaled box");
  EXPECT_NEAR(signed_volume(t), 8.0 * v, 1e-3 * v);
  const Vec3 x(0.3f, -0.2f, 0.1f);
  const Vec3 direct = Affine::translation(Vec3(1, 2, 3)).apply(Affine::rotation(Vec3(1, 1, 0), 0.7f).apply(2.0f * x));
  EXPECT_LT((a.apply(x) - direct).norm(), 1e-5f);

  Mesh both = b;
  append(both, mirrored);
  EXPECT_EQ(both.num_faces(), 2 * b.num_faces());
  EXPECT_EQ(both.nodes.size(), 2u);
  EXPECT_EQ(both.face_node.back(), 1);
  EXPECT_TRUE(is_closed_oriented(both));
  EXPECT_NEAR(signed_volume(both), 2 * v, 1e-3);
}

TEST(Primitives, ClosedCheckDetectsDefects) {
  Mesh b = make_box(Vec3(1, 1, 1), 0.5f);
  ASSERT_TRUE(is_closed_oriented(b));
  Mesh flipped = b;
  std::swap(flipped.F(3, 1), flipped.F(3, 2));
  EXPECT_FALSE(is_closed_oriented(flipped));
  Mesh open = b;
  open.F.conservativeResize(open.F.rows() - 1, 3);
  EXPECT_FALSE(is_closed_oriented(open));
}

TEST(Primitives, BadInputThrows) {
  EXPECT_THROW(make_box(Vec3(1, -1, 1), 0.1f), InputError);
  EXPECT_THROW(make_box(Vec3(1, 1, 1), 0.0f), InputError);
  EXPECT_THROW(make_frustum(0.0f, 1.0f, 1.0f, 16), InputError);
  EXPECT_THROW(make_ellipsoid(Vec3(1, NAN, 1), 2), InputError);
  EXPECT_THROW(make_torus(0.5f, 0.6f, 16, 8), InputError);
  EXPECT_THROW(make_lathe({{0, 0}}, 16), InputError);
  EXPECT_THROW(make_lathe({{0, 0}, {1, 0}, {0, 0.5f}, {1, 1}, {0, 1}}, 16), InputError);  // touches the axis
  EXPECT_THROW(make_loft({{Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)}}), InputError);
  EXPECT_THROW(make_loft({{Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)}, {Vec3(0, 0, 1), Vec3(1, 0, 1)}}), InputError);
  EXPECT_THROW(make_tube({Vec3(0, 0, 0), Vec3(0, 0, 1)}, {0.1f}), InputError);
  EXPECT_THROW(make_tube({Vec3(0, 0, 0), Vec3(0, 0, 0)}, {0.1f, 0.1f}), InputError);
  EXPECT_THROW(Affine::rotation(Vec3::Zero(), 1.0f), InputError);
}

}  // namespace
}  // namespace inspire::synth
