// Remeshing: parts take the query's edge length; shape and orientation are kept.
#include "assembly/remesh.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "core/error.h"
#include "geometry/ray_scene.h"
#include "lpsb_cut.h"
#include "synth/primitives.h"  // signed_volume
#include "test_util.h"

namespace inspire {
namespace {

using synth::signed_volume;

// Largest distance from the remeshed vertices to the original surface.
float hausdorff_one_way(const Mesh& from, const Mesh& to) {
  const RayScene s(to);
  float d = 0;
  for (Eigen::Index i = 0; i < from.V.rows(); ++i) d = std::max(d, s.closest_point(from.V.row(i).transpose()).distance);
  return d;
}

TEST(Remesh, LpsbPartsTakeTheQuerysEdgeLength) {
  const auto dir = test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "labeled library not available";
  for (const char* cls : {"Airplane", "Chair", "Human", "FourLeg", "Teddy"}) {
    const auto cut = test::lpsb_cut(*dir, cls);
    ASSERT_TRUE(cut) << cls;
    for (float factor : {0.5f, 2.0f}) {
      // The query's tessellation made finer / coarser than the part's own.
      RemeshOptions o;
      o.target_edge_length = factor * mean_edge_length(cut->part);
      const RemeshResult r = remesh(cut->part, o);
      const float rel = r.mean_edge_after / o.target_edge_length;
      std::printf("%-16s target %.4f (x%.1f of the part's %.4f): mean edge %.4f (%.2f), %d -> %d faces, %.0f ms\n",
                  cut->name.c_str(), o.target_edge_length, factor, r.mean_edge_before, r.mean_edge_after, rel,
                  cut->part.num_faces(), r.mesh.num_faces(), 1e3 * r.seconds);
      EXPECT_NEAR(rel, 1.0f, 0.2f) << cls;
      EXPECT_GT(r.mesh.num_faces(), 0);
      EXPECT_LT(hausdorff_one_way(r.mesh, cut->part), 0.02f * cut->diag) << cls;
    }
    const RemeshResult m = remesh_to_match(cut->part, cut->query);
    EXPECT_NEAR(m.mean_edge_after / mean_edge_length(cut->query), 1.0f, 0.2f) << cls;
  }
}

TEST(Remesh, SphereKeepsOrientationAndShape) {
  const Mesh s = test::make_sphere({0, 0, 0}, 1.0f, 2);
  RemeshOptions o;
  o.target_edge_length = 0.1f;
  const RemeshResult r = remesh(s, o);
  EXPECT_NEAR(r.mean_edge_after / 0.1f, 1.0f, 0.2f);
  EXPECT_GT(signed_volume(r.mesh), 0);  // still outward
  EXPECT_LT(hausdorff_one_way(r.mesh, s), 0.02f);
  // A flipped input stays flipped (orientation follows the input, not CGAL's choice).
  Mesh flipped = s;
  for (Eigen::Index f = 0; f < flipped.F.rows(); ++f) std::swap(flipped.F(f, 1), flipped.F(f, 2));
  EXPECT_LT(signed_volume(remesh(flipped, o).mesh), 0);
}

TEST(Remesh, SoupWithDuplicatesAndOpenBorderWorks) {
  // Two boxes sharing a face position (non-manifold soup) and an open part of a sphere.
  Mesh soup = test::merge(test::make_box({0, 0, 0}, {1, 1, 1}), test::make_box({1, 0, 0}, {2, 1, 1}));
  RemeshOptions o;
  o.target_edge_length = 0.2f;
  const RemeshResult r = remesh(soup, o);
  EXPECT_GT(r.mesh.num_faces(), soup.num_faces());
  EXPECT_NEAR(r.mean_edge_after / 0.2f, 1.0f, 0.25f);
  EXPECT_TRUE(r.mesh.V.allFinite());
  Mesh cap = test::make_sphere({0, 0, 0}, 1.0f, 3);
  std::vector<int> top;
  for (int f = 0; f < cap.num_faces(); ++f)
    if (cap.V(cap.F(f, 0), 2) > 0.3f) top.push_back(f);
  const RemeshResult c = remesh(extract_faces(cap, top), o);
  EXPECT_GT(c.mesh.num_faces(), 0);
}

TEST(Remesh, BadInputThrows) {
  const Mesh box = test::make_box({0, 0, 0}, {1, 1, 1});
  RemeshOptions o;
  EXPECT_THROW(remesh(box, o), InputError);  // no target
  o.target_edge_length = -1;
  EXPECT_THROW(remesh(box, o), InputError);
  o.target_edge_length = 0.1f;
  EXPECT_THROW(remesh(Mesh{}, o), InputError);
  EXPECT_THROW(remesh_to_match(box, Mesh{}), InputError);
  EXPECT_FLOAT_EQ(mean_edge_length(Mesh{}), 0.0f);
  Mesh bad_index = box;
  bad_index.F(0, 0) = -3;
  EXPECT_THROW(remesh(bad_index, o), InputError);
  Mesh nan = box;
  nan.V(1, 1) = std::nanf("");
  EXPECT_THROW(remesh(nan, o), InputError);
}

}  // namespace
}  // namespace inspire
