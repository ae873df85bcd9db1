// Placement: 4-PCS + ICP (and the symmetry variant) put a part back where it belongs.
#include "assembly/place.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

#include "assembly/similarity.h"
#include "core/error.h"
#include "io/export_mesh.h"
#include "lpsb_cut.h"
#include "test_util.h"

namespace inspire {
namespace {

Eigen::Matrix4f random_similarity(std::mt19937_64& rng, float diag) {
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f), ls(std::log(0.5f), std::log(2.0f));
  Eigen::Quaternionf q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  return similarity_matrix(q.toRotationMatrix(), std::exp(ls(rng)), Vec3(u(rng), u(rng), u(rng)) * diag);
}

Vec3 centroid(const Mesh& m) { return m.V.colwise().mean().transpose(); }

TEST(Place, LpsbPartsGoBackWhereTheyCameFrom) {
  const auto dir = test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "labeled library not available";
  // Classes whose body (the model minus one part) has no rotational symmetry: a cup without its
  // handle or a vase has no defined orientation about its axis.
  const char* classes[] = {"Airplane", "Ant", "Armadillo", "Bird", "Chair", "Fish", "FourLeg", "Hand", "Human", "Teddy"};
  std::mt19937_64 rng(2024);
  int trials = 0, ok = 0;
  std::vector<double> secs;
  for (const char* cls : classes) {
    // The first model of the class, cut at the label closest to 20% of its area.
    const auto cut = test::lpsb_cut(*dir, cls, 0.2);
    ASSERT_TRUE(cut) << cls;
    int model_ok = 0;
    for (int t = 0; t < 10; ++t) {
      const Eigen::Matrix4f G = random_similarity(rng, cut->diag);
      Mesh source = cut->model;  // the library model, in a frame of its own
      transform_mesh(source, G);
      PlacementOptions po;
      po.seed = 100 + static_cast<std::uint64_t>(trials);
      const PlacementResult r = place_suggestion(cut->query, source, cut->part_faces, po);
      secs.push_back(r.seconds);
      ++trials;
      // Ground truth: G^-1 takes the source back to the query's frame.
      const Eigen::Matrix4f truth = G.inverse();
      const SimilarityParts pt = decompose_similarity(truth), pr = decompose_similarity(r.transform);
      const float rot_err = rotation_angle_deg(pt.rotation, pr.rotation);
      const Mesh truth_part = transformed_part(source, cut->part_faces, truth);
      // Translation error: where the placed part's centroid lands, share of the model's diagonal.
      const float trans_err = (centroid(r.part) - centroid(truth_part)).norm() / cut->diag;
      const bool good = rot_err <= 2.0f && trans_err <= 0.01f;
      if (good) {
        ++ok;
        ++model_ok;
      }
      if (!good || std::getenv("INSPIRE_VERBOSE"))
        std::printf("  %s trial %d: rotation error %.2f deg, translation error %.4f diag, confidence %.2f, %s, %.3f s\n",
                    cut->name.c_str(), t, rot_err, trans_err, r.confidence, r.method.c_str(), r.seconds);
      if (good) {
        EXPECT_TRUE(r.confident) << cut->name;
      }
    }
    std::printf("%-20s %2d/10 placed within 2 deg and 1%% of the diagonal\n", cut->name.c_str(), model_ok);
  }
  std::sort(secs.begin(), secs.end());
  std::printf("placement success %d/%d (%.1f%%), median %.3f s per placement\n", ok, trials, 100.0 * ok / trials,
              secs[secs.size() / 2]);
  EXPECT_EQ(trials, 100);
  EXPECT_GE(ok, 95);
}

TEST(Place, BoxOnBoxWithScaleAndRotation) {
  // An L-shaped block (two boxes) and the same block rotated, scaled and moved with a third box
  // as the part.
  Mesh body = test::merge(test::make_box({0, 0, 0}, {2, 1, 0.5f}), test::make_box({0, 1, 0}, {0.6f, 2.5f, 0.5f}));
  body = test::merge(body, test::make_sphere({1.6f, 0.5f, 0.6f}, 0.3f, 2));
  const Mesh part_mesh = test::make_box({1.8f, 0.8f, 0}, {2.4f, 1.6f, 0.4f});
  Mesh model = test::merge(body, part_mesh);
  std::vector<int> part;
  for (int f = body.num_faces(); f < model.num_faces(); ++f) part.push_back(f);
  std::mt19937_64 rng(5);
  const Eigen::Matrix4f G = random_similarity(rng, 3.0f);
  Mesh source = model;
  transform_mesh(source, G);
  const PlacementResult r = place_suggestion(body, source, part);
  ASSERT_TRUE(r.confident) << r.message;
  EXPECT_GE(r.confidence, 0.6f);
  const SimilarityParts pt = decompose_similarity(G.inverse()), pr = decompose_similarity(r.transform);
  EXPECT_LT(rotation_angle_deg(pt.rotation, pr.rotation), 3.0f);
  EXPECT_NEAR(pr.scale / pt.scale, 1.0f, 0.03f);
  EXPECT_LT((centroid(r.part) - centroid(part_mesh)).norm(), 0.05f);
  EXPECT_EQ(r.part.num_faces(), part_mesh.num_faces());
  EXPECT_FALSE(r.candidates.empty());
}

TEST(Place, UnrelatedShapesGiveExplicitLowConfidence) {
  // A long thin rod cannot lie on a sphere: the result must say so, not pretend.
  const Mesh query = test::make_sphere({0, 0, 0}, 1.0f, 3);
  Mesh rod = test::make_box({0, 0, 0}, {10, 0.2f, 0.2f});
  rod = test::merge(rod, test::make_box({4, -3, 0}, {4.2f, 3, 0.2f}));
  const PlacementResult r = place_suggestion(query, rod, {0, 1, 2});
  EXPECT_FALSE(r.confident);
  EXPECT_LT(r.confidence, 0.5f);
  EXPECT_FALSE(r.message.empty());
  EXPECT_EQ(r.part.num_faces(), 3);
  EXPECT_TRUE(r.transform.allFinite());
}

TEST(Place, BadInputThrows) {
  const Mesh box = test::make_box({0, 0, 0}, {1, 1, 1});
  EXPECT_THROW(place_suggestion(Mesh{}, box, {0}), InputError);
  EXPECT_THROW(place_suggestion(box, Mesh{}, {0}), InputError);
  EXPECT_THROW(place_suggestion(box, box, {12}), InputError);
  EXPECT_THROW(place_suggestion(box, box, {-1}), InputError);
  Mesh bad = box;
  bad.V(0, 0) = std::nanf("");
  EXPECT_THROW(place_suggestion(bad, box, {0}), InputError);
  Mesh bad_index = box;
  bad_index.F(0, 0) = 99;
  EXPECT_THROW(place_suggestion(box, bad_index, {0}), InputError);
}

TEST(Place, SeededAndDeterministic) {
  const Mesh body = test::merge(test::make_box({0, 0, 0}, {2, 1, 0.5f}), test::make_box({0, 1, 0}, {0.6f, 2.5f, 0.5f}));
  Mesh source = body;
  std::mt19937_64 rng(9);
  transform_mesh(source, random_similarity(rng, 2.0f));
  const PlacementResult a = place_suggestion(body, source, {0});
  const PlacementResult b = place_suggestion(body, source, {0});
  EXPECT_TRUE(a.transform.isApprox(b.transform));
  EXPECT_EQ(a.confidence, b.confidence);
}

}  // namespace
}  // namespace inspire
