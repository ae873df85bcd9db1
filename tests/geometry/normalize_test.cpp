// Unit-cube normalization: the longest side of the bounding box of the faces' vertices becomes
// 1, centred in [0,1]^3; vertices no face uses do not count (stray vertices in a file, or the
// vertices of a part cut out of a mesh).
#include "geometry/normalize.h"

#include <gtest/gtest.h>

namespace inspire {
namespace {

// Two triangles spanning x in [0, 2] and y, z in [0, 1].
Mesh two_triangles() {
  Mesh m;
  m.V.resize(4, 3);
  m.V << 0, 0, 0, 2, 0, 0, 2, 1, 0, 0, 1, 1;
  m.F.resize(2, 3);
  m.F << 0, 1, 2, 0, 2, 3;
  m.face_node = {0, 0};
  m.nodes = {"mesh"};
  return m;
}

TEST(Normalize, LongestSideBecomesOneAndTheBoxIsCentred) {
  Mesh m = two_triangles();
  const Similarity t = normalize_to_unit_cube(m);
  EXPECT_NEAR(t.scale, 0.5f, 1e-6f);
  const Vec3 lo = m.V.colwise().minCoeff().transpose(), hi = m.V.colwise().maxCoeff().transpose();
  EXPECT_NEAR(hi.x() - lo.x(), 1.0f, 1e-6f);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(0.5f * (lo(a) + hi(a)), 0.5f, 1e-6f) << "axis " << a;
}

TEST(Normalize, VerticesNoFaceUsesDoNotCount) {
  const Mesh clean = two_triangles();
  Mesh stray = clean;
  stray.V.conservativeResize(6, 3);
  stray.V.row(4) = Vec3(-40, 7, 3).transpose();  // far away, used by no face
  stray.V.row(5) = Vec3(9, -2, 100).transpose();
  const Similarity a = unit_cube_transform(clean), b = unit_cube_transform(stray);
  EXPECT_NEAR(a.scale, b.scale, 1e-6f);
  EXPECT_LT((a.translation - b.translation).norm(), 1e-5f);
}

TEST(Normalize, CutMeshIsNormalizedByWhatIsLeft) {
  // Dropping the second triangle (the only one reaching z = 1) keeps all four vertices; the
  // box is then 2 x 1 x 0 and its centre moves to z = 0.
  Mesh m = two_triangles();
  m.F.conservativeResize(1, 3);
  m.face_node = {0};
  const Similarity t = unit_cube_transform(m);
  EXPECT_NEAR(t.scale, 0.5f, 1e-6f);
  EXPECT_NEAR(t.apply(Vec3(0, 0, 0)).z(), 0.5f, 1e-6f);
}

TEST(Normalize, NoFacesFallsBackToEveryVertexAndEmptyIsIdentity) {
  Mesh cloud;
  cloud.V.resize(2, 3);
  cloud.V << 0, 0, 0, 4, 0, 0;
  EXPECT_NEAR(unit_cube_transform(cloud).scale, 0.25f, 1e-6f);
  EXPECT_EQ(unit_cube_transform(Mesh{}).scale, 1.0f);
}

}  // namespace
}  // namespace inspire
