// Rand Index error (Chen et al. 2009) against a brute-force count over pairs.
#include "eval/rand_index.h"

#include <gtest/gtest.h>

#include <random>

#include "core/error.h"

namespace inspire {
namespace {

double brute(const std::vector<int>& a, const std::vector<int>& b) {
  double dis = 0, pairs = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = i + 1; j < a.size(); ++j) {
      ++pairs;
      dis += (a[i] == a[j]) != (b[i] == b[j]);
    }
  return pairs > 0 ? dis / pairs : 0.0;
}

TEST(RandIndex, MatchesBruteForceOnRandomLabelings) {
  std::mt19937 rng(4);
  for (int t = 0; t < 30; ++t) {
    const int n = 2 + static_cast<int>(rng() % 200);
    std::uniform_int_distribution<int> la(0, 1 + static_cast<int>(rng() % 6)), lb(-3, static_cast<int>(rng() % 9));
    std::vector<int> a(static_cast<std::size_t>(n)), b(static_cast<std::size_t>(n));
    for (auto& x : a) x = la(rng);
    for (auto& x : b) x = 1000000 * lb(rng);  // sparse, negative and huge label values
    EXPECT_NEAR(rand_index_error(a, b), brute(a, b), 1e-12);
  }
}

TEST(RandIndex, KnownValues) {
  const std::vector<int> a = {0, 0, 1, 1};
  EXPECT_EQ(rand_index_error(a, a), 0.0);
  EXPECT_EQ(rand_index_error(a, std::vector<int>{5, 5, 9, 9}), 0.0);  // renaming is no error
  // One segment against two halves: the 4 cross pairs of 6 disagree.
  EXPECT_NEAR(rand_index_error(a, std::vector<int>{0, 0, 0, 0}), 4.0 / 6.0, 1e-12);
  EXPECT_NEAR(rand_index_error(a, std::vector<int>{0, 1, 2, 3}), 2.0 / 6.0, 1e-12);
  EXPECT_EQ(rand_index_error(std::vector<int>{3}, std::vector<int>{4}), 0.0);
  EXPECT_NEAR(rand_index_error_mean(a, {{0, 0, 1, 1}, {0, 0, 0, 0}}), 2.0 / 6.0, 1e-12);
}

TEST(RandIndex, BadInput) {
  EXPECT_THROW(rand_index_error(std::vector<int>{1, 2}, std::vector<int>{1}), InputError);
  EXPECT_THROW(rand_index_error_mean(std::vector<int>{1, 2}, {}), InputError);
  EXPECT_THROW(rand_index_error_mean(std::vector<int>{1, 2}, {{1, 2}, {1}}), InputError);
}

}  // namespace
}  // namespace inspire
