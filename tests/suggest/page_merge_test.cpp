// Merged pages of several libraries interleave by relevance (suggest/page_merge.h).
#include "suggest/page_merge.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace inspire;

TEST(PageMerge, InterleavesLibrariesByRelevance) {
  // The first library's page is long and weak after its first card, the second's strong: its
  // cards come before the first library's weak ones, not after all of them.
  const std::vector<std::vector<float>> rel = {{0.9f, 0.5f, 0.45f, 0.4f}, {0.8f, 0.7f, 0.6f}};
  const std::vector<MergedCard> m = merge_pages(rel);
  ASSERT_EQ(m.size(), 7u);
  const std::vector<int> libs = {0, 1, 1, 1, 0, 0, 0};
  for (std::size_t k = 0; k < m.size(); ++k) EXPECT_EQ(m[k].library, libs[k]) << k;
  // Each library's own order is kept, every card once.
  int last[2] = {-1, -1};
  for (const MergedCard& c : m) {
    EXPECT_EQ(c.position, last[c.library] + 1);
    last[c.library] = c.position;
  }
  EXPECT_EQ(last[0], 3);
  EXPECT_EQ(last[1], 2);
}

TEST(PageMerge, KeepsEachPageOrderEvenWhenItIsNotSorted) {
  // A page ordered by its own ranking (novelty), not by relevance: its order wins inside it.
  const std::vector<std::vector<float>> rel = {{0.5f, 0.9f}, {0.7f}};
  const std::vector<MergedCard> m = merge_pages(rel);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0].library, 1);
  EXPECT_EQ(m[1].library, 0);
  EXPECT_EQ(m[1].position, 0);
  EXPECT_EQ(m[2].position, 1);
}

TEST(PageMerge, EmptyPagesTiesAndNaN) {
  EXPECT_TRUE(merge_pages({}).empty());
  EXPECT_TRUE(merge_pages({{}, {}}).empty());
  const std::vector<MergedCard> tie = merge_pages({{0.5f}, {0.5f}});
  ASSERT_EQ(tie.size(), 2u);
  EXPECT_EQ(tie[0].library, 0);
  const std::vector<MergedCard> nan = merge_pages({{std::nanf("")}, {0.1f}});
  ASSERT_EQ(nan.size(), 2u);
  EXPECT_EQ(nan[0].library, 1);
}
