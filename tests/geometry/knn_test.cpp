// The kNN index against brute force: knn, nearest, radius, knn_self, and nearest_below (a search
// that starts from a known bound).
#include "geometry/knn.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "core/error.h"

namespace inspire {
namespace {

MatX3f random_points(int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  MatX3f p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) = Vec3(u(rng), u(rng), u(rng)).transpose();
  return p;
}

// Indices of the k nearest rows of p to q by brute force (ties to the lower index), with their
// squared distances.
std::vector<std::pair<float, int>> brute(const MatX3f& p, const Vec3& q, int k) {
  std::vector<std::pair<float, int>> all;
  for (int i = 0; i < p.rows(); ++i) all.push_back({(p.row(i).transpose() - q).squaredNorm(), i});
  std::sort(all.begin(), all.end());
  all.resize(static_cast<size_t>(std::min<int>(k, static_cast<int>(all.size()))));
  return all;
}

TEST(KnnIndex, KnnNearestAndRadiusAgreeWithBruteForce) {
  const MatX3f p = random_points(500, 1);
  const KnnIndex index(p);
  EXPECT_EQ(index.size(), 500);
  EXPECT_EQ(index.dim(), 3);
  const MatX3f queries = random_points(100, 2);
  for (int t = 0; t < queries.rows(); ++t) {
    const Vec3 q = queries.row(t).transpose();
    const auto want = brute(p, q, 8);
    const auto got = index.knn(q.data(), 8);
    ASSERT_EQ(got.size(), 8u);
    for (size_t j = 0; j < got.size(); ++j) {
      EXPECT_EQ(got[j].index, want[j].second) << "query " << t << " rank " << j;
      EXPECT_NEAR(got[j].dist2, want[j].first, 1e-6f);
    }
    EXPECT_EQ(index.nearest(q.data()).index, want[0].second);
    const float r = std::sqrt(want[5].first) * 1.0001f;
    const auto in = index.radius(q.data(), r);
    EXPECT_EQ(in.size(), 6u) << "query " << t;
    for (size_t j = 1; j < in.size(); ++j) EXPECT_LE(in[j - 1].dist2, in[j].dist2);
  }
}

TEST(KnnIndex, KnnSelfExcludesThePointAndPadsShortRows) {
  const MatX3f p = random_points(50, 3);
  const KnnIndex index(p);
  std::vector<float> d2;
  const std::vector<int> nn = index.knn_self(4, &d2);
  ASSERT_EQ(nn.size(), 200u);
  for (int i = 0; i < 50; ++i) {
    const auto want = brute(p, p.row(i).transpose(), 5);  // itself first
    for (int j = 0; j < 4; ++j) {
      EXPECT_NE(nn[static_cast<size_t>(4 * i + j)], i);
      EXPECT_EQ(nn[static_cast<size_t>(4 * i + j)], want[static_cast<size_t>(j + 1)].second);
    }
  }
  const KnnIndex two(random_points(2, 4));
  const std::vector<int> short_rows = two.knn_self(3);
  ASSERT_EQ(short_rows.size(), 6u);
  EXPECT_EQ(short_rows[0], 1);
  EXPECT_EQ(short_rows[1], -1);
  EXPECT_EQ(short_rows[2], -1);
}

// nearest_below: the plain nearest whenever it lies below the bound (from the right candidate,
// from a loose one), none when it does not.
TEST(KnnIndex, BoundedNearestGivesThePlainAnswer) {
  const MatX3f p = random_points(2000, 5);
  const KnnIndex index(p);
  const MatX3f queries = random_points(300, 6);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> pick(0, 1999);
  for (int t = 0; t < queries.rows(); ++t) {
    const Vec3 q = queries.row(t).transpose();
    const KnnHit n = index.nearest(q.data());
    const float tight = index.bound_to(q.data(), n.index);
    EXPECT_GE(tight, n.dist2);
    EXPECT_EQ(index.nearest_below(q.data(), tight).index, n.index) << "query " << t;
    const int other = pick(rng);
    const KnnHit loose = index.nearest_below(q.data(), index.bound_to(q.data(), other));
    EXPECT_EQ(loose.index, n.index) << "query " << t;
    EXPECT_NEAR(loose.dist2, n.dist2, 1e-7f);
    EXPECT_EQ(index.nearest_below(q.data(), 0.99f * n.dist2).index, -1);
    EXPECT_EQ(index.nearest_below(q.data(), 0.0f).index, -1);
  }
}

TEST(KnnIndex, EmptyAndBadInput) {
  const KnnIndex empty(MatX3f(0, 3));
  const float q[3] = {0, 0, 0};
  EXPECT_EQ(empty.size(), 0);
  EXPECT_EQ(empty.nearest(q).index, -1);
  EXPECT_EQ(empty.nearest_below(q, 1.0f).index, -1);
  EXPECT_TRUE(empty.knn(q, 3).empty());
  EXPECT_TRUE(empty.radius(q, 1.0f).empty());
  EXPECT_TRUE(empty.knn_self(2).empty());
  MatX3f bad = random_points(10, 8);
  bad(4, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(KnnIndex{bad}, InputError);
  EXPECT_THROW(KnnIndex(nullptr, 3, 3), InputError);
  EXPECT_THROW(KnnIndex(bad.data(), 3, 0), InputError);
  const KnnIndex ok(random_points(10, 9));
  EXPECT_EQ(ok.knn(q, 0).size(), 0u);
  EXPECT_EQ(ok.knn(q, 20).size(), 10u);  // k larger than the set: all of it
}

}  // namespace
}  // namespace inspire
