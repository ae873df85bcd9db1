// The query-scale estimate from correspondences: a known scale comes back, an identical query
// gets 1, estimates clamp, nothing voting gives 1; the rescaled samples keep their centroid.
#include "suggest/query_scale.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace inspire {
namespace {

MatX3f random_points(int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  MatX3f p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) = Vec3(u(rng), u(rng), u(rng)).transpose();
  return p;
}

// Model samples matched one to one to the query samples, scores falling with the index.
CorrespondenceResult identity_matches(int n) {
  CorrespondenceResult r;
  for (int i = 0; i < n; ++i) {
    r.score.push_back(1.0f - static_cast<float>(i) / static_cast<float>(n));
    r.best_match.push_back(i);
  }
  return r;
}

// The query is the model grown by 1 / s about the cube's centre (as a cut that shrank its box).
MatX3f grown(const MatX3f& model, float s) {
  MatX3f q = model;
  for (Eigen::Index i = 0; i < q.rows(); ++i) q.row(i) = (Vec3::Constant(0.5f) + (model.row(i).transpose() - Vec3::Constant(0.5f)) / s).transpose();
  return q;
}

TEST(QueryScale, KnownScaleComesBackAndAnIdenticalQueryGetsOne) {
  const MatX3f model = random_points(900, 7);
  const std::vector<const MatX3f*> models = {&model};
  const std::vector<CorrespondenceResult> matches = {identity_matches(900)};
  for (float s : {0.6f, 0.8f, 0.9f})
    EXPECT_NEAR(estimate_query_scale(grown(model, s), models, matches), s, 0.01f) << "scale " << s;
  EXPECT_NEAR(estimate_query_scale(model, models, matches), 1.0f, 1e-5f);
}

TEST(QueryScale, WrongMatchesOnAFewModelsAreOutvoted) {
  // Three models agree on 0.75; two others match at random (their medians are far off).
  const MatX3f model = random_points(900, 11);
  const MatX3f query = grown(model, 0.75f);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> pick(0, 899);
  CorrespondenceResult noise = identity_matches(900);
  for (int& m : noise.best_match) m = pick(rng);
  const MatX3f far = random_points(900, 12) * 0.2f;  // a small model: its ratios are low
  const std::vector<const MatX3f*> models = {&model, &far, &model, &far, &model};
  const std::vector<CorrespondenceResult> matches = {identity_matches(900), noise, identity_matches(900), noise,
                                                     identity_matches(900)};
  EXPECT_NEAR(estimate_query_scale(query, models, matches), 0.75f, 0.01f);
}

TEST(QueryScale, ClampsAndGivesOneWhenNothingVotes) {
  const MatX3f model = random_points(600, 5);
  const std::vector<const MatX3f*> models = {&model};
  const std::vector<CorrespondenceResult> matches = {identity_matches(600)};
  QueryScaleOptions o;
  EXPECT_NEAR(estimate_query_scale(grown(model, 0.3f), models, matches, o), o.min_scale, 1e-6f);
  // A model larger than the query: never above 1.
  EXPECT_LE(estimate_query_scale(grown(model, 1.5f), models, matches, o), 1.0f);
  EXPECT_EQ(estimate_query_scale(model, {}, {}, o), 1.0f);
  CorrespondenceResult none = identity_matches(600);
  std::fill(none.best_match.begin(), none.best_match.end(), -1);  // an empty query's matches
  EXPECT_EQ(estimate_query_scale(model, models, {none}, o), 1.0f);
  o.confident = 0;
  EXPECT_EQ(estimate_query_scale(grown(model, 0.8f), models, matches, o), 1.0f);
}

TEST(QueryScale, RescaledSamplesKeepTheirCentroid) {
  SampleSet s;
  s.P = random_points(200, 9);
  s.sdf.assign(200, 0.2f);
  const Vec3 c = s.P.colwise().mean().transpose();
  const SampleSet half = rescale_samples(s, 0.5f, true);
  EXPECT_LT((half.P.colwise().mean().transpose() - c).norm(), 1e-5f);
  EXPECT_NEAR((half.P.row(3) - half.P.row(8)).norm(), 0.5f * (s.P.row(3) - s.P.row(8)).norm(), 1e-5f);
  EXPECT_FLOAT_EQ(half.sdf[0], 0.1f);
  EXPECT_FLOAT_EQ(rescale_samples(s, 0.5f, false).sdf[0], 0.2f);
  EXPECT_EQ(rescale_samples(SampleSet{}, 0.5f, true).P.rows(), 0);
}

}  // namespace
}  // namespace inspire
