#include "geometry/principal_frame.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "core/error.h"

namespace inspire {
namespace {

TEST(PrincipalFrame, FindsTheAxesOfARotatedBox) {
  // Points spread over a box of half sizes 0.6 x 0.25 x 0.1, turned and moved.
  const Eigen::Matrix3f R = Eigen::AngleAxisf(0.9f, Vec3(1, 2, -1).normalized()).toRotationMatrix();
  const Vec3 t(3, -2, 1);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1, 1);
  MatX3f P(4000, 3);
  for (int i = 0; i < P.rows(); ++i) P.row(i) = (R * Vec3(0.6f * u(rng), 0.25f * u(rng), 0.1f * u(rng)) + t).transpose();
  const PrincipalFrame f = principal_frame(P);
  EXPECT_LT((f.centre - t).norm(), 0.02f);
  for (int k = 0; k < 3; ++k) EXPECT_GT(std::abs(f.axes.col(k).dot(R.col(k))), 0.99f) << "axis " << k;
  EXPECT_GT(f.variances(0), f.variances(1));
  EXPECT_GT(f.variances(1), f.variances(2));
  EXPECT_NEAR(f.axes.determinant(), 1.0f, 1e-4f);
  EXPECT_GT(f.mean_distance, 0.2f);
  EXPECT_LT(f.mean_distance, 0.6f);
}

TEST(PrincipalFrame, DegenerateAndBadInput) {
  MatX3f one(4, 3);
  one.rowwise() = Eigen::RowVector3f(1, 2, 3);
  const PrincipalFrame f = principal_frame(one);
  EXPECT_FLOAT_EQ(f.mean_distance, 0.0f);
  EXPECT_TRUE(f.axes.isIdentity());
  EXPECT_THROW(principal_frame(MatX3f(0, 3)), InputError);
  one(2, 1) = std::nanf("");
  EXPECT_THROW(principal_frame(one), InputError);
}

}  // namespace
}  // namespace inspire
