#include "search/mmr.h"

#include <gtest/gtest.h>

#include <algorithm>

using namespace inspire;

namespace {
// Items 0..5: 0,1,2 are near-duplicates of each other; 3,4 are another group; 5 is alone.
float group_sim(int a, int b) {
  auto g = [](int x) { return x < 3 ? 0 : (x < 5 ? 1 : 2); };
  return a == b ? 1.0f : (g(a) == g(b) ? 0.95f : 0.1f);
}
}  // namespace

TEST(Mmr, LambdaOneKeepsRanking) {
  std::vector<int> c = {0, 1, 2, 3, 4, 5};
  std::vector<float> rel = {0.9f, 0.89f, 0.88f, 0.7f, 0.69f, 0.5f};
  MmrOptions o;
  o.lambda = 1.0f;
  o.count = 6;
  EXPECT_EQ(mmr_diversify(c, rel, group_sim, o), c);
}

TEST(Mmr, DiversifiesNearDuplicates) {
  std::vector<int> c = {0, 1, 2, 3, 4, 5};
  std::vector<float> rel = {0.9f, 0.89f, 0.88f, 0.7f, 0.69f, 0.5f};
  MmrOptions o;  // paper's lambda 0.3
  o.count = 3;
  auto d = mmr_diversify(c, rel, group_sim, o);
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0], 0);  // the most relevant always comes first
  // One from each group before any second near-duplicate.
  EXPECT_EQ(d[1], 3);
  EXPECT_EQ(d[2], 5);
}

TEST(Mmr, CountLargerThanCandidatesAndEmpty) {
  std::vector<int> c = {7, 8};
  std::vector<float> rel = {0.2f, 0.4f};
  MmrOptions o;
  o.count = 10;
  auto d = mmr_diversify(c, rel, [](int, int) { return 0.0f; }, o);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_EQ(d[0], 8);  // highest relevance first, even if not first in the list
  EXPECT_TRUE(mmr_diversify({}, {}, [](int, int) { return 0.0f; }, o).empty());
}

// Relevance before diversity: with a margin, a pick never jumps to a candidate far below the
// most relevant one left, however different it is.
TEST(Mmr, MarginKeepsPicksNearTheBestLeft) {
  std::vector<int> c = {0, 1, 2, 3, 4, 5};
  std::vector<float> rel = {0.9f, 0.89f, 0.88f, 0.7f, 0.69f, 0.5f};
  MmrOptions o;
  o.count = 6;
  o.margin = 0.05f;
  const auto d = mmr_diversify(c, rel, group_sim, o);
  ASSERT_EQ(d.size(), 6u);
  // The first group (within 0.05 of each other) comes before any of the tail, then the second.
  EXPECT_EQ(std::vector<int>(d.begin(), d.begin() + 3), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(std::vector<int>(d.begin() + 3, d.end()), (std::vector<int>{3, 4, 5}));
  for (std::size_t k = 1; k < d.size(); ++k) {
    float top = 0;
    for (std::size_t j = k; j < d.size(); ++j) top = std::max(top, rel[static_cast<std::size_t>(d[j])]);
    EXPECT_GE(rel[static_cast<std::size_t>(d[k])], top - o.margin);
  }
  // A margin wide enough to hold every candidate is plain MMR.
  o.margin = 1.0f;
  MmrOptions plain;
  plain.count = 6;
  EXPECT_EQ(mmr_diversify(c, rel, group_sim, o), mmr_diversify(c, rel, group_sim, plain));
}
