#include "descriptors/panorama.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "core/error.h"
#include "sampling/sample_surface.h"
#include "test_util.h"

namespace inspire {
namespace {

// A table: a rectangular top on four legs.
Mesh table() {
  Mesh m = test::make_box(Vec3(-0.6f, -0.35f, 0.40f), Vec3(0.6f, 0.35f, 0.45f));
  for (float x : {-0.55f, 0.5f})
    for (float y : {-0.3f, 0.25f}) m = test::merge(m, test::make_box(Vec3(x, y, 0), Vec3(x + 0.05f, y + 0.05f, 0.4f)));
  return m;
}

// A lollipop: a ball on a stick.
Mesh lollipop() {
  return test::merge(test::make_sphere(Vec3(0, 0, 0.7f), 0.25f, 3), test::make_box(Vec3(-0.03f, -0.03f, -0.6f), Vec3(0.03f, 0.03f, 0.45f)));
}

Mesh moved(Mesh m, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1, 1), s(0.3f, 3.0f);
  const Eigen::Matrix3f R = Eigen::AngleAxisf(3.1f * u(rng), Vec3(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
  const float scale = s(rng);
  const Vec3 t(5 * u(rng), 5 * u(rng), 5 * u(rng));
  for (int i = 0; i < m.num_vertices(); ++i) m.V.row(i) = (scale * (R * m.V.row(i).transpose()) + t).transpose();
  return m;
}

Panorama panorama_of(const Mesh& m, std::uint64_t seed, const PanoramaOptions& o = {}) {
  SampleSurfaceOptions so;
  so.seed = seed;
  return compute_panorama(RayScene(m), sample_surface(m, so), o);
}

TEST(Panorama, ShapeAndRangeOfTheResult) {
  const Mesh m = table();
  SampleSurfaceOptions so;
  const SampleSet s = sample_surface(m, so);
  const PanoramaOptions o;
  const std::vector<float> maps = panorama_maps(RayScene(m), principal_frame(s.P), o);
  ASSERT_EQ(maps.size(), static_cast<std::size_t>(6 * o.angles * o.heights));
  int hits = 0;
  for (float v : maps) {
    EXPECT_GE(v, 0.0f);
    EXPECT_LE(v, 1.0f);
    hits += v > 0;
  }
  EXPECT_GT(hits, static_cast<int>(maps.size()) / 10);
  const Panorama p = panorama_of(m, 1);
  ASSERT_EQ(p.features.size(), static_cast<std::size_t>(6 * o.angular_coefficients * o.axial_coefficients));
  for (float v : p.features) EXPECT_GE(v, 0.0f);
  EXPECT_FLOAT_EQ(panorama_distance(p, p), 0.0f);
  PanoramaIndex index;
  EXPECT_EQ(index.add(p), 0);
  EXPECT_EQ(index.add(panorama_of(lollipop(), 2)), 1);
  const std::vector<float> sim = index.scan(p, 0.5f);
  ASSERT_EQ(sim.size(), 2u);
  EXPECT_FLOAT_EQ(sim[0], 1.0f);
  EXPECT_NEAR(sim[1], std::exp(-panorama_distance(p, panorama_of(lollipop(), 2)) / 0.5f), 1e-5f);
  EXPECT_LT(sim[1], sim[0]);
  EXPECT_EQ(index.memory_bytes(), 2 * p.features.size() * sizeof(float));
}

TEST(Panorama, InvariantToRotationScaleAndTranslationAndDiscriminative) {
  std::mt19937 rng(29);
  const Panorama t0 = panorama_of(table(), 1);
  const Panorama l0 = panorama_of(lollipop(), 2);
  const float apart = panorama_distance(t0, l0);
  EXPECT_GT(apart, 0.0f);
  for (int trial = 0; trial < 4; ++trial) {
    const float dt = panorama_distance(t0, panorama_of(moved(table(), rng), 10 + trial));
    const float dl = panorama_distance(l0, panorama_of(moved(lollipop(), rng), 20 + trial));
    EXPECT_LT(dt, 0.35f * apart) << "table, trial " << trial;
    EXPECT_LT(dl, 0.35f * apart) << "lollipop, trial " << trial;
  }
  // A box of other proportions is told apart from the table too.
  const Panorama slab = panorama_of(test::make_box(Vec3(0, 0, 0), Vec3(1, 0.3f, 0.3f)), 3);
  EXPECT_GT(panorama_distance(t0, slab), 2 * panorama_distance(t0, panorama_of(moved(table(), rng), 30)));
}

TEST(Panorama, BlobRoundTripAndDamage) {
  const Panorama p = panorama_of(lollipop(), 4);
  std::vector<std::uint8_t> b = p.to_bytes();
  const Panorama q = Panorama::from_bytes(b);
  EXPECT_TRUE(q.compatible(p));
  EXPECT_EQ(q.options, p.options);
  EXPECT_FLOAT_EQ(panorama_distance(p, q), 0.0f);
  EXPECT_THROW(Panorama::from_bytes(b.data(), b.size() - 9), InputError);
  EXPECT_THROW(Panorama::from_bytes(b.data(), 10), InputError);
  b[b.size() / 2] ^= 0x40;
  EXPECT_THROW(Panorama::from_bytes(b), InputError);
  std::vector<std::uint8_t> other = p.to_bytes();
  other[3] = 9;  // version
  EXPECT_THROW(Panorama::from_bytes(other), InputError);
}

TEST(Panorama, RefusesBadOptionsAndIncompatiblePanoramas) {
  PanoramaOptions o;
  o.angular_coefficients = o.angles;  // more than angles / 2
  EXPECT_THROW(check_panorama_options(o), InputError);
  o = {};
  o.power = 0;
  EXPECT_THROW(check_panorama_options(o), InputError);
  o = {};
  o.extent = -1;
  EXPECT_THROW(panorama_of(table(), 1, o), InputError);
  EXPECT_THROW(panorama_features(std::vector<float>(10), PanoramaOptions{}), InputError);
  PanoramaOptions small;
  small.axial_coefficients = 4;
  EXPECT_THROW(panorama_distance(panorama_of(table(), 1), panorama_of(table(), 1, small)), InputError);
  PanoramaIndex index;
  index.add(panorama_of(table(), 1));
  EXPECT_THROW(index.add(panorama_of(table(), 1, small)), InputError);
  EXPECT_THROW(index.add(Panorama{}), InputError);
  EXPECT_THROW(index.scan(panorama_of(table(), 1, small), 1.0f), InputError);
  const Mesh point_mesh = test::make_box(Vec3(0, 0, 0), Vec3(0, 0, 0));
  PrincipalFrame flat;
  EXPECT_THROW(panorama_maps(RayScene(point_mesh), flat, PanoramaOptions{}), InputError);
}

}  // namespace
}  // namespace inspire
