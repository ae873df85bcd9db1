#include "search/neighbourhood_rerank.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "core/error.h"

using namespace inspire;

namespace {

// Points on a line; similarity falls off with distance. Two classes: a tight cluster of
// points near 0 and a chain of points spaced so that its ends are far apart but every point is
// close to its neighbour in the chain.
struct Toy {
  std::vector<float> x;
  std::vector<int> cls;
  float sim(float a, float b) const { return std::exp(-std::abs(a - b)); }
  std::vector<float> row(float q) const {
    std::vector<float> r;
    for (float v : x) r.push_back(sim(q, v));
    return r;
  }
};

Toy make_toy() {
  Toy t;
  for (int i = 0; i < 6; ++i) {
    t.x.push_back(0.05f * static_cast<float>(i));  // class 0 near 0
    t.cls.push_back(0);
  }
  for (int i = 0; i < 8; ++i) {
    t.x.push_back(1.0f + 0.25f * static_cast<float>(i));  // class 1: a chain from 1 to 2.75
    t.cls.push_back(1);
  }
  return t;
}

NeighbourhoodGraph graph_of(const Toy& t, RerankOptions o = {}) {
  o.neighbours = 4;
  o.weight_scale = 2.0f;
  return NeighbourhoodGraph::build(static_cast<int>(t.x.size()),
                                   [&](int i) { return t.row(t.x[static_cast<std::size_t>(i)]); }, o);
}

}  // namespace

TEST(NeighbourhoodRerank, PullsAChainTogetherThatRawSimilarityTearsApart) {
  const Toy t = make_toy();
  const NeighbourhoodGraph g = graph_of(t);
  ASSERT_EQ(g.size(), 14);
  // Query at the start of the chain: raw similarity ranks the class-0 cluster (distance ~0.8)
  // above the far end of the chain (distance ~1.5); the graph sees they are one chain.
  const std::vector<float> raw = t.row(1.0f);
  const std::vector<float> re = g.rerank(raw);
  auto class1_in_top = [&](const std::vector<float>& s, int top) {
    std::vector<int> order(s.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return s[static_cast<std::size_t>(a)] > s[static_cast<std::size_t>(b)]; });
    int c = 0;
    for (int k = 0; k < top; ++k) c += t.cls[static_cast<std::size_t>(order[static_cast<std::size_t>(k)])] == 1;
    return c;
  };
  EXPECT_LT(class1_in_top(raw, 8), 8);
  EXPECT_GT(class1_in_top(re, 8), class1_in_top(raw, 8));
  for (float v : re) EXPECT_TRUE(std::isfinite(v));
}

TEST(NeighbourhoodRerank, ExcludedModelIsNobodysNeighbour) {
  const Toy t = make_toy();
  const NeighbourhoodGraph g = graph_of(t);
  // Leave model 7 out, with the query right on it: the re-ranking must behave as if it were
  // not in the library.
  const int ex = 7;
  const float q = t.x[ex];
  // The excluded model's own similarity to the query has no influence on anyone's score.
  std::vector<float> q_hi = t.row(q), q_lo = t.row(q);
  q_hi[ex] = 1.0f;
  q_lo[ex] = 0.0f;
  const std::vector<float> s_hi = g.rerank(q_hi, ex), s_lo = g.rerank(q_lo, ex);
  for (std::size_t i = 0; i < s_hi.size(); ++i)
    if (static_cast<int>(i) != ex) {
      EXPECT_FLOAT_EQ(s_hi[i], s_lo[i]) << i;
    }
  // Without the exclusion, the same change does move the scores (so the check above can fail).
  const std::vector<float> n_hi = g.rerank(q_hi), n_lo = g.rerank(q_lo);
  float moved = 0;
  for (std::size_t i = 0; i < n_hi.size(); ++i)
    if (static_cast<int>(i) != ex) moved += std::abs(n_hi[i] - n_lo[i]);
  EXPECT_GT(moved, 1e-4f);
}

TEST(NeighbourhoodRerank, DisabledKeepsTheRawScores) {
  const Toy t = make_toy();
  RerankOptions o;
  o.enabled = false;
  const NeighbourhoodGraph g = graph_of(t, o);
  const std::vector<float> raw = t.row(1.3f);
  EXPECT_EQ(g.rerank(raw), raw);
}

TEST(NeighbourhoodRerank, EdgeCasesAndBadInput) {
  // Empty and one-model libraries.
  const NeighbourhoodGraph empty = NeighbourhoodGraph::build(0, [](int) { return std::vector<float>{}; });
  EXPECT_TRUE(empty.rerank({}).empty());
  const NeighbourhoodGraph one = NeighbourhoodGraph::build(1, [](int) { return std::vector<float>{1.0f}; });
  const std::vector<float> r1 = one.rerank({0.4f});
  ASSERT_EQ(r1.size(), 1u);
  EXPECT_TRUE(std::isfinite(r1[0]));
  // Identical models (all similarities 1) must not divide by zero.
  const NeighbourhoodGraph same = NeighbourhoodGraph::build(5, [](int) { return std::vector<float>(5, 1.0f); });
  for (float v : same.rerank(std::vector<float>(5, 1.0f))) EXPECT_TRUE(std::isfinite(v));
  // Wrong sizes and options.
  const Toy t = make_toy();
  const NeighbourhoodGraph g = graph_of(t);
  EXPECT_THROW(g.rerank({0.1f, 0.2f}), InputError);
  EXPECT_THROW(NeighbourhoodGraph::build(3, [](int) { return std::vector<float>(2, 0.5f); }), InputError);
  RerankOptions bad;
  bad.neighbours = 0;
  EXPECT_THROW(NeighbourhoodGraph::build(3, [](int) { return std::vector<float>(3, 0.5f); }, bad), InputError);
  bad = {};
  bad.weight_scale = -1;
  EXPECT_THROW(NeighbourhoodGraph::build(3, [](int) { return std::vector<float>(3, 0.5f); }, bad), InputError);
}
