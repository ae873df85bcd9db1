// Gluing: contact gaps close, far geometry stays, nothing turns inside out.
#include "assembly/glue.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "assembly/similarity.h"
#include "core/error.h"
#include "lpsb_cut.h"
#include "synth/primitives.h"  // signed_volume
#include "test_util.h"

namespace inspire {
namespace {

using synth::signed_volume;

TEST(Glue, LpsbPartPulledOffIsGluedBack) {
  const auto dir = test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "labeled library not available";
  for (const char* cls : {"Airplane", "Chair", "Human", "FourLeg", "Teddy", "Cup"}) {
    const auto cut = test::lpsb_cut(*dir, cls);
    ASSERT_TRUE(cut) << cls;
    const GlueTarget target(cut->query);
    // Contact vertices: part vertices on the query surface before the part is pulled off.
    std::vector<int> contact;
    for (int i = 0; i < cut->part.num_vertices(); ++i)
      if (target.distance(cut->part.V.row(i).transpose(), 0.01f * cut->diag) <= 1e-3f * cut->diag) contact.push_back(i);
    ASSERT_FALSE(contact.empty()) << cls;
    // Pull the part away from the query's centre by 1% of the diagonal.
    const Vec3 dirn = (cut->part.V.colwise().mean() - cut->query.V.colwise().mean()).normalized().transpose();
    Mesh moved = cut->part;
    for (Eigen::Index i = 0; i < moved.V.rows(); ++i) moved.V.row(i) += 0.01f * cut->diag * dirn.transpose();
    auto largest_gap = [&](const Mesh& m) {
      float g = 0;
      for (int i : contact) g = std::max(g, target.distance(m.V.row(i).transpose(), cut->diag));
      return g / cut->diag;
    };
    const float before = largest_gap(moved);
    const GlueResult r = target.glue(moved);
    const float after = largest_gap(r.part);
    std::printf("%-16s contact %4zu vertices: largest gap %.4f -> %.4f of the diagonal, %d moved, %.1f ms\n",
                cut->name.c_str(), contact.size(), before, after, r.moved_vertices, 1e3 * r.seconds);
    EXPECT_GT(before, 0.004f) << cls;  // the test is meaningful: the gap was there
    EXPECT_LT(after, 0.005f) << cls;
    EXPECT_TRUE(r.touching);
    EXPECT_EQ(r.flipped_faces, 0);
    EXPECT_EQ(r.part.num_faces(), moved.num_faces());
    EXPECT_EQ(r.part.F, moved.F);
    // Vertices beyond the threshold (plus the filter's reach) do not move.
    const float reach = (GlueOptions{}.threshold + GlueOptions{}.filter_radius) * target.diagonal();
    for (int i = 0; i < moved.num_vertices(); ++i)
      if (target.distance(moved.V.row(i).transpose(), 2 * reach) > 1.01f * reach) {
        ASSERT_EQ((r.part.V.row(i) - moved.V.row(i)).norm(), 0.0f) << cls << " vertex " << i;
      }
  }
}

TEST(Glue, BoxHoveringOverSphereLandsOnItAndStaysOutward) {
  const Mesh sphere = test::make_sphere({0, 0, 0}, 1.0f, 4);
  // A finely tessellated box (a subdivided sphere squashed would do; here a box of many small
  // faces built from a sphere's topology) sitting 0.03 above the north pole.
  Mesh blob = test::make_sphere({0, 0, 1.28f}, 0.25f, 3);
  const double vol0 = signed_volume(blob);
  const GlueResult r = glue_part(blob, sphere);
  EXPECT_TRUE(r.touching);
  EXPECT_GT(r.gap_before, 0.02f);
  EXPECT_LT(r.gap_after, 0.2f * r.gap_before);
  EXPECT_EQ(r.flipped_faces, 0);
  EXPECT_GT(signed_volume(r.part) * vol0, 0);
  EXPECT_GT(r.moved_vertices, 0);
  EXPECT_LT(r.moved_vertices, blob.num_vertices());  // the top of the blob stays
}

TEST(Glue, PartsThatDoNotTouchAreLeftAlone) {
  const Mesh sphere = test::make_sphere({0, 0, 0}, 1.0f, 3);
  const Mesh far = test::make_box({3, 3, 3}, {4, 4, 4});
  const GlueResult r = glue_part(far, sphere);
  EXPECT_FALSE(r.touching);
  EXPECT_EQ(r.moved_vertices, 0);
  EXPECT_EQ(r.part.V, far.V);
}

TEST(Glue, NeverTurnsAPartInsideOut) {
  // A thin plate just above a sphere: pulling every vertex all the way down would fold it.
  const Mesh sphere = test::make_sphere({0, 0, 0}, 1.0f, 4);
  Mesh plate = test::make_sphere({0, 0, 1.02f}, 0.3f, 3);
  for (Eigen::Index i = 0; i < plate.V.rows(); ++i) plate.V(i, 2) = 1.02f + 0.1f * (plate.V(i, 2) - 1.02f);
  GlueOptions o;
  o.threshold = 0.2f;  // everything is within reach
  o.full_share = 1.0f;
  o.filter_radius = 0;
  const GlueResult r = glue_part(plate, sphere, o);
  EXPECT_EQ(r.flipped_faces, 0);
  EXPECT_GT(signed_volume(r.part) * signed_volume(plate), 0);
}

TEST(Glue, BadInputThrows) {
  const Mesh box = test::make_box({0, 0, 0}, {1, 1, 1});
  EXPECT_THROW(GlueTarget{Mesh{}}, InputError);
  EXPECT_THROW(glue_part(Mesh{}, box), InputError);
  Mesh bad = box;
  bad.V(0, 0) = std::nanf("");
  EXPECT_THROW(glue_part(bad, box), InputError);
  EXPECT_THROW(glue_part(box, bad), InputError);
  Mesh bad_index = box;
  bad_index.F(3, 1) = 100;
  EXPECT_THROW(glue_part(bad_index, box), InputError);
}

}  // namespace
}  // namespace inspire
