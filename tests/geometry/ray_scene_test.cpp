#include "geometry/ray_scene.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <thread>
#include <vector>

#include "core/error.h"
#include "test_util.h"

namespace inspire {
namespace {

using test::make_box;
using test::make_sphere;

Vec3 random_unit(std::mt19937& rng) {
  std::normal_distribution<float> g(0.0f, 1.0f);
  Vec3 d(g(rng), g(rng), g(rng));
  return d.normalized();
}

TEST(RayScene, HitsBoxWallsWithStoredNormals) {
  const Mesh box = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  const RayScene scene(box);
  EXPECT_EQ(scene.num_faces(), 12);
  Ray r;
  r.origin = Vec3(0.5f, 0.5f, 0.5f);
  r.dir = Vec3(1, 0, 0);
  const RayHit h = scene.intersect(r);
  ASSERT_TRUE(h.hit());
  EXPECT_NEAR(h.t, 0.5f, 1e-5f);
  EXPECT_NEAR(h.normal.x(), 1.0f, 1e-5f);  // make_box is outward-facing
  EXPECT_NEAR(h.normal.norm(), 1.0f, 1e-5f);
  EXPECT_NEAR(h.normal.dot(scene.face_normals().row(h.face).transpose()), 1.0f, 1e-6f);

  r.tfar = 0.4f;  // stops short of the wall
  EXPECT_FALSE(scene.intersect(r).hit());
  EXPECT_FALSE(scene.occluded(r));
  r.tfar = 0.6f;
  EXPECT_TRUE(scene.occluded(r));
}

TEST(RayScene, FacingFilterSkipsNearWallFromOutside) {
  const RayScene scene(make_box(Vec3(0, 0, 0), Vec3(1, 1, 1)));
  Ray r;
  r.origin = Vec3(-1.0f, 0.3f, 0.6f);
  r.dir = Vec3(1, 0, 0);
  const RayHit any = scene.intersect(r, FacingFilter::kAny);
  const RayHit front = scene.intersect(r, FacingFilter::kFront);
  const RayHit back = scene.intersect(r, FacingFilter::kBack);
  ASSERT_TRUE(any.hit() && front.hit() && back.hit());
  EXPECT_NEAR(any.t, 1.0f, 1e-5f);
  EXPECT_NEAR(front.t, 1.0f, 1e-5f);
  EXPECT_NEAR(back.t, 2.0f, 1e-5f);  // entered through the front of x=0, left through the back of x=1
  EXPECT_GT(back.normal.dot(r.dir), 0.0f);
  EXPECT_LT(front.normal.dot(r.dir), 0.0f);
}

TEST(RayScene, IgnoreFaceSkipsOriginFace) {
  const Mesh box = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  for (bool robust : {false, true}) {
    const RayScene scene(box, {.robust = robust});
    // Start just outside the x=0 wall heading inward: the wall is hit first...
    Ray r;
    r.origin = Vec3(-1e-3f, 0.3f, 0.6f);
    r.dir = Vec3(1, 0, 0);
    const RayHit wall = scene.intersect(r);
    ASSERT_TRUE(wall.hit());
    EXPECT_NEAR(wall.t, 1e-3f, 1e-5f);
    // ...unless it is the ignored face; then the far wall is.
    r.ignore_face = wall.face;
    const RayHit far = scene.intersect(r);
    ASSERT_TRUE(far.hit());
    EXPECT_NEAR(far.t, 1.001f, 1e-5f);
    EXPECT_NE(far.face, wall.face);
    EXPECT_TRUE(scene.occluded(r));
    EXPECT_EQ(scene.crossings(r).count, 1);
  }
}

TEST(RayScene, BatchModesAgreeWithSingleRays) {
  const Mesh s = make_sphere(Vec3(0.2f, -0.1f, 0.3f), 0.7f, 3);
  const RayScene scene(s);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-0.9f, 0.9f);
  std::vector<Ray> rays(203);  // not a multiple of 16
  for (auto& r : rays) {
    r.origin = Vec3(u(rng), u(rng), u(rng));
    r.dir = random_unit(rng);
    r.tnear = 1e-4f;
  }
  rays[5].ignore_face = 3;
  int hits = 0;
  for (FacingFilter facing : {FacingFilter::kAny, FacingFilter::kBack}) {
    std::vector<RayHit> ref(rays.size());
    for (size_t i = 0; i < rays.size(); ++i) ref[i] = scene.intersect(rays[i], facing);
    for (RayBatchMode mode : {RayBatchMode::kAuto, RayBatchMode::kSingle, RayBatchMode::kStream, RayBatchMode::kPacket16}) {
      std::vector<RayHit> got(rays.size());
      scene.intersect(rays, got, facing, mode);
      for (size_t i = 0; i < rays.size(); ++i) {
        ASSERT_EQ(got[i].face, ref[i].face) << "ray " << i << " mode " << static_cast<int>(mode);
        if (ref[i].hit()) {
          EXPECT_NEAR(got[i].t, ref[i].t, 1e-4f);
        }
      }
    }
    for (const auto& r : ref) hits += r.hit();
  }
  EXPECT_GT(hits, 100);  // the test exercised real hits
}

TEST(RayScene, CrossingParityTellsInsideFromOutside) {
  const RayScene scene(make_sphere(Vec3(0, 0, 0), 1.0f, 3));
  std::mt19937 rng(11);
  int inside_odd = 0, outside_even = 0, valid_in = 0, valid_out = 0;
  for (int i = 0; i < 200; ++i) {
    Ray in;
    in.origin = 0.5f * random_unit(rng);
    in.dir = random_unit(rng);
    const RayCrossings ci = scene.crossings(in);
    if (!ci.ambiguous) {
      ++valid_in;
      inside_odd += ci.count % 2 == 1;
    }
    Ray out;
    out.origin = 1.5f * random_unit(rng);
    out.dir = random_unit(rng);
    const RayCrossings co = scene.crossings(out);
    if (!co.ambiguous) {
      ++valid_out;
      outside_even += co.count % 2 == 0;
      EXPECT_TRUE(co.count == 0 || co.count == 2) << co.count;
    }
  }
  EXPECT_GT(valid_in, 190);
  EXPECT_GT(valid_out, 190);
  EXPECT_EQ(inside_odd, valid_in);
  EXPECT_EQ(outside_even, valid_out);

  // A line through the centre crosses twice; a ray starting at the centre once.
  Ray r;
  r.origin = Vec3(-3, 0.01f, 0.02f);
  r.dir = Vec3(1, 0, 0);
  EXPECT_EQ(scene.crossings(r).count, 2);
  r.origin = Vec3(0, 0.01f, 0.02f);
  EXPECT_EQ(scene.crossings(r).count, 1);
}

TEST(RayScene, ClosestPointOnBoxAndSphere) {
  const RayScene box(make_box(Vec3(0, 0, 0), Vec3(1, 1, 1)));
  ClosestPoint c = box.closest_point(Vec3(2.0f, 0.5f, 0.25f));
  ASSERT_TRUE(c.found());
  EXPECT_NEAR(c.distance, 1.0f, 1e-5f);
  EXPECT_NEAR((c.point - Vec3(1.0f, 0.5f, 0.25f)).norm(), 0.0f, 1e-5f);
  c = box.closest_point(Vec3(2.0f, 2.0f, 2.0f));  // nearest is the corner
  EXPECT_NEAR((c.point - Vec3(1, 1, 1)).norm(), 0.0f, 1e-5f);
  c = box.closest_point(Vec3(0.5f, 0.5f, 0.9f));  // inside: nearest wall z=1
  EXPECT_NEAR(c.distance, 0.1f, 1e-5f);
  EXPECT_FALSE(box.closest_point(Vec3(3, 3, 3), 0.5f).found());

  const RayScene sphere(make_sphere(Vec3(0, 0, 0), 1.0f, 4));
  std::mt19937 rng(3);
  for (int i = 0; i < 50; ++i) {
    const Vec3 p = (0.2f + 0.1f * static_cast<float>(i)) * random_unit(rng);
    const ClosestPoint q = sphere.closest_point(p);
    ASSERT_TRUE(q.found());
    EXPECT_NEAR(q.distance, std::abs(p.norm() - 1.0f), 4e-3f);  // flat facets lie inside the sphere
    EXPECT_NEAR((q.point - p).norm(), q.distance, 1e-5f);
  }
}

TEST(RayScene, ConcurrentQueriesMatchSerial) {
  const RayScene scene(make_sphere(Vec3(0, 0, 0), 1.0f, 4));
  std::mt19937 rng(5);
  std::vector<Ray> rays(4000);
  for (auto& r : rays) {
    r.origin = 0.9f * random_unit(rng);
    r.dir = random_unit(rng);
  }
  std::vector<RayHit> serial(rays.size());
  scene.intersect(rays, serial);
  std::vector<RayHit> par(rays.size());
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (size_t i = static_cast<size_t>(t); i < rays.size(); i += 4) par[i] = scene.intersect(rays[i]);
    });
  for (auto& th : threads) th.join();
  for (size_t i = 0; i < rays.size(); ++i) {
    ASSERT_TRUE(serial[i].hit());
    EXPECT_EQ(par[i].face, serial[i].face);
  }
}

TEST(RayScene, EmptyMeshNeverHits) {
  const RayScene scene{Mesh{}};
  Ray r;
  EXPECT_FALSE(scene.intersect(r).hit());
  EXPECT_EQ(scene.crossings(r).count, 0);
  EXPECT_FALSE(scene.closest_point(Vec3(0, 0, 0)).found());
}

TEST(RayScene, MovedSceneStillWorks) {
  RayScene a(make_box(Vec3(0, 0, 0), Vec3(1, 1, 1)));
  RayScene b(std::move(a));
  Ray r;
  r.origin = Vec3(0.5f, 0.5f, 0.5f);
  EXPECT_TRUE(b.intersect(r).hit());
}

TEST(RayScene, BadInputThrowsInputError) {
  Mesh m = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  m.V(3, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(RayScene{m}, InputError);
  m = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  m.F(4, 2) = 8;
  EXPECT_THROW(RayScene{m}, InputError);
  m.F(4, 2) = -1;
  EXPECT_THROW(RayScene{m}, InputError);
}

}  // namespace
}  // namespace inspire
