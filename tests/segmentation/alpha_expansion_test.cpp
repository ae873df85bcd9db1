// Alpha-expansion with Potts terms against brute force on small problems.
#include "segmentation/alpha_expansion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace inspire {
namespace {

double energy(const std::vector<float>& unary, int L, const std::vector<PottsEdge>& edges, const std::vector<int>& l) {
  double e = 0;
  for (std::size_t p = 0; p < l.size(); ++p) e += unary[p * static_cast<std::size_t>(L) + static_cast<std::size_t>(l[p])];
  for (const auto& ed : edges)
    if (l[static_cast<std::size_t>(ed.a)] != l[static_cast<std::size_t>(ed.b)]) e += ed.weight;
  return e;
}

TEST(AlphaExpansion, WithinTwiceTheOptimumAndUsuallyOptimalOnRandomProblems) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  int optimal = 0;
  const int trials = 40;
  for (int t = 0; t < trials; ++t) {
    const int n = 7, L = 3;
    std::vector<float> unary(static_cast<std::size_t>(n * L));
    for (auto& v : unary) v = 2.0f * u(rng);
    std::vector<PottsEdge> edges;
    for (int a = 0; a < n; ++a)
      for (int b = a + 1; b < n; ++b)
        if (u(rng) < 0.4f) edges.push_back({a, b, 0.8f * u(rng)});
    const AlphaExpansionResult r = alpha_expansion(unary, L, edges);
    ASSERT_EQ(static_cast<int>(r.labels.size()), n);
    EXPECT_NEAR(r.energy, energy(unary, L, edges, r.labels), 1e-4);
    double best = 1e30;
    std::vector<int> l(static_cast<std::size_t>(n), 0);
    for (int code = 0; code < 2187; ++code) {  // 3^7
      int c = code;
      for (int p = 0; p < n; ++p, c /= 3) l[static_cast<std::size_t>(p)] = c % 3;
      best = std::min(best, energy(unary, L, edges, l));
    }
    EXPECT_LE(r.energy, 2.0 * best + 1e-6);  // the Potts guarantee of alpha-expansion
    optimal += r.energy <= best + 1e-5;
  }
  EXPECT_GE(optimal, trials * 3 / 4);
}

TEST(AlphaExpansion, SmoothnessCleansANoisyChain) {
  // 40 nodes in a chain, true labels 0 then 1, with a few flipped unaries.
  const int n = 40, L = 2;
  std::vector<float> unary(static_cast<std::size_t>(n * L));
  for (int p = 0; p < n; ++p) {
    int truth = p < 20 ? 0 : 1;
    if (p == 5 || p == 30) truth = 1 - truth;  // noise
    unary[static_cast<std::size_t>(p * L + truth)] = 0.0f;
    unary[static_cast<std::size_t>(p * L + 1 - truth)] = 1.0f;
  }
  std::vector<PottsEdge> edges;
  for (int p = 0; p + 1 < n; ++p) edges.push_back({p, p + 1, 0.8f});
  const auto r = alpha_expansion(unary, L, edges);
  for (int p = 0; p < n; ++p) EXPECT_EQ(r.labels[static_cast<std::size_t>(p)], p < 20 ? 0 : 1) << p;
  // Without smoothness the noise stays.
  const auto raw = alpha_expansion(unary, L, {});
  EXPECT_EQ(raw.labels[5], 1);
}

TEST(AlphaExpansion, FixedNodesKeepTheirLabelAndBadEdgesAreIgnored) {
  const int L = 2;
  std::vector<float> unary = {0, 5, 0, 5, 0, 5, 0, 5};  // everyone prefers 0
  std::vector<PottsEdge> edges = {{0, 1, 10}, {1, 2, 10}, {2, 3, 10}, {3, 9, 1}, {-1, 2, 1}, {1, 1, 3}, {0, 2, -4}};
  const auto r = alpha_expansion(unary, L, edges, {1, 1, 0, 0}, {1, 0, 0, 0});
  EXPECT_EQ(r.labels[0], 1);  // fixed
  EXPECT_TRUE(std::isfinite(r.energy));
  for (int l : r.labels) EXPECT_TRUE(l == 0 || l == 1);
  EXPECT_TRUE(alpha_expansion({}, 3, {}).labels.empty());
}


// Nodes whose unary cost for alpha exceeds their own by more than their total edge weight are
// left out of the move (exact): on problems where that prunes most nodes, the result is still a
// local minimum of every single-node change (each is an expansion move) and within the Potts
// bound of the optimum.
TEST(AlphaExpansion, PrunedMovesStillReachALocalMinimum) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int t = 0; t < 30; ++t) {
    const int n = 8, L = 3;
    std::vector<float> unary(static_cast<std::size_t>(n * L));
    for (auto& v : unary) v = u(rng) < 0.5f ? 0.1f * u(rng) : 3.0f + 10.0f * u(rng);  // wide spread: most labels pruned
    std::vector<PottsEdge> edges;
    for (int a = 0; a < n; ++a)
      for (int b = a + 1; b < n; ++b)
        if (u(rng) < 0.5f) edges.push_back({a, b, 2.0f * u(rng)});
    const AlphaExpansionResult r = alpha_expansion(unary, L, edges);
    const double e = energy(unary, L, edges, r.labels);
    EXPECT_NEAR(r.energy, e, 1e-4);
    std::vector<int> l = r.labels;
    for (int p = 0; p < n; ++p)
      for (int a = 0; a < L; ++a) {
        const int keep = l[static_cast<std::size_t>(p)];
        l[static_cast<std::size_t>(p)] = a;
        EXPECT_GE(energy(unary, L, edges, l), e - 1e-5) << "trial " << t << " node " << p << " label " << a;
        l[static_cast<std::size_t>(p)] = keep;
      }
    double best = 1e30;
    for (int code = 0; code < 6561; ++code) {  // 3^8
      int c = code;
      for (int p = 0; p < n; ++p, c /= 3) l[static_cast<std::size_t>(p)] = c % 3;
      best = std::min(best, energy(unary, L, edges, l));
    }
    EXPECT_LE(e, 2.0 * best + 1e-6);
  }
}

TEST(AlphaExpansion, CycleLimitsStopEarlyWithoutRaisingTheEnergy) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int n = 300, L = 5;
  std::vector<float> unary(static_cast<std::size_t>(n * L));
  for (auto& v : unary) v = u(rng);
  std::vector<PottsEdge> edges;
  for (int p = 0; p < n; ++p)
    for (int q : {p + 1, p + 7, p + 31})
      if (q < n) edges.push_back({p, q, 0.6f * u(rng)});
  std::vector<int> init(static_cast<std::size_t>(n), 0);
  const double e0 = energy(unary, L, edges, init);
  const AlphaExpansionResult full = alpha_expansion(unary, L, edges, init);
  AlphaExpansionOptions one;
  one.max_cycles = 1;
  const AlphaExpansionResult first = alpha_expansion(unary, L, edges, init, {}, one);
  EXPECT_EQ(first.cycles, 1);
  EXPECT_LT(first.energy, e0);
  EXPECT_LE(full.energy, first.energy + 1e-6);
  EXPECT_GE(full.cycles, 2);  // the last sweep finds nothing
  AlphaExpansionOptions gain;
  gain.min_cycle_gain = 0.5;  // any sweep gains less than half the energy after the first
  const AlphaExpansionResult g = alpha_expansion(unary, L, edges, init, {}, gain);
  EXPECT_LE(g.cycles, 2);
  EXPECT_LT(g.energy, e0);
  EXPECT_NEAR(g.energy, energy(unary, L, edges, g.labels), 1e-3);
}

}  // namespace
}  // namespace inspire
