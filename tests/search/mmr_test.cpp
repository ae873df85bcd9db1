#include "search/mmr.h"

#include <gtest/gtest.h>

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
