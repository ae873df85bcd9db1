#include "sampling/sample_surface.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "sampling/sample_blob.h"
#include "test_util.h"

using namespace inspire;

TEST(SampleSurface, DeterministicAndOnSurface) {
  Mesh box = test::make_box(Vec3(0, 0, 0), Vec3(1, 2, 3));
  SampleSurfaceOptions o;
  o.count = 2000;
  o.seed = 7;
  SampleSet a = sample_surface(box, o), b = sample_surface(box, o);
  ASSERT_EQ(a.size(), 2000);
  EXPECT_TRUE(a.P.isApprox(b.P));
  EXPECT_EQ(a.face, b.face);
  o.seed = 8;
  EXPECT_FALSE(sample_surface(box, o).P.isApprox(a.P));
  for (int i = 0; i < a.size(); ++i) {
    const Vec3 p = a.P.row(i);
    // On the surface: at least one coordinate sits on a face of the box.
    const float d = std::min({std::abs(p.x()), std::abs(p.x() - 1), std::abs(p.y()), std::abs(p.y() - 2),
                              std::abs(p.z()), std::abs(p.z() - 3)});
    EXPECT_LT(d, 1e-5f);
    EXPECT_NEAR(a.N.row(i).norm(), 1.0f, 1e-5f);
  }
}

TEST(SampleSurface, UniformByArea) {
  // Box 1 x 2 x 3: faces normal to z have area 2 each of total 22, i.e. share 4/22.
  Mesh box = test::make_box(Vec3(0, 0, 0), Vec3(1, 2, 3));
  SampleSurfaceOptions o;
  o.count = 20000;
  SampleSet s = sample_surface(box, o);
  int z_faces = 0;
  for (int i = 0; i < s.size(); ++i) z_faces += std::abs(s.N(i, 2)) > 0.9f;
  EXPECT_NEAR(static_cast<double>(z_faces) / s.size(), 4.0 / 22.0, 0.015);
}

TEST(SampleSurface, ZeroAreaFacesNeverChosenAndEmptyMesh) {
  Mesh m = test::make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  m.F.conservativeResize(13, 3);
  m.F.row(12) << 0, 0, 1;  // degenerate
  m.face_node.push_back(0);
  SampleSet s = sample_surface(m);
  for (int f : s.face) EXPECT_NE(f, 12);
  Mesh flat;
  flat.V.resize(3, 3);
  flat.V << 0, 0, 0, 1, 0, 0, 2, 0, 0;
  flat.F.resize(1, 3);
  flat.F << 0, 1, 2;
  EXPECT_EQ(sample_surface(flat).size(), 0);
}

TEST(SampleBlob, RoundTripAndCorruption) {
  SampleSet s = sample_surface(test::make_sphere(Vec3(0, 0, 0), 1, 2));
  s.sdf.assign(static_cast<size_t>(s.size()), 0.25f);
  auto bytes = samples_to_bytes(s);
  SampleSet t = samples_from_bytes(bytes);
  EXPECT_TRUE(t.P.isApprox(s.P));
  EXPECT_TRUE(t.N.isApprox(s.N));
  EXPECT_EQ(t.face, s.face);
  EXPECT_EQ(t.sdf, s.sdf);
  auto bad = bytes;
  bad[bad.size() / 2] ^= 0x40;
  EXPECT_THROW(samples_from_bytes(bad), InputError);
  bad = bytes;
  bad.resize(bad.size() - 5);
  EXPECT_THROW(samples_from_bytes(bad), InputError);
  EXPECT_THROW(samples_from_bytes(std::vector<std::uint8_t>{1, 2, 3}), InputError);
}
