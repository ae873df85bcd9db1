#include "eval/retrieval_metrics.h"

#include <gtest/gtest.h>

using namespace inspire;

TEST(RetrievalMetrics, PerfectRanking) {
  auto s = score_ranking({"a", "a", "b", "b", "c"}, "a", 2);
  EXPECT_EQ(s.count, 1);
  EXPECT_DOUBLE_EQ(s.nn, 1);
  EXPECT_DOUBLE_EQ(s.ft, 1);
  EXPECT_DOUBLE_EQ(s.st, 1);
  EXPECT_NEAR(s.dcg, 1, 1e-12);
}

TEST(RetrievalMetrics, WorstRanking) {
  auto s = score_ranking({"b", "b", "c", "c", "a", "a"}, "a", 2);
  EXPECT_DOUBLE_EQ(s.nn, 0);
  EXPECT_DOUBLE_EQ(s.ft, 0);
  EXPECT_DOUBLE_EQ(s.st, 0);
  EXPECT_GT(s.dcg, 0);
  EXPECT_LT(s.dcg, 0.6);
}

TEST(RetrievalMetrics, SecondTierCountsHitsUpToTwiceTheClass) {
  // relevant = 2: first tier = top 2, second tier = top 4.
  auto s = score_ranking({"a", "b", "c", "a", "b"}, "a", 2);
  EXPECT_DOUBLE_EQ(s.nn, 1);
  EXPECT_DOUBLE_EQ(s.ft, 0.5);
  EXPECT_DOUBLE_EQ(s.st, 1.0);
}

TEST(RetrievalMetrics, MeanOverQueriesAndUnscorable) {
  RetrievalScores t;
  accumulate(t, score_ranking({"a", "b"}, "a", 1));
  accumulate(t, score_ranking({"a", "b"}, "b", 1));
  accumulate(t, score_ranking({"a", "b"}, "z", 0));  // no relevant results: not counted
  auto m = finish_mean(t);
  EXPECT_EQ(m.count, 2);
  EXPECT_DOUBLE_EQ(m.nn, 0.5);
}

TEST(RetrievalMetrics, InterpolatedPrecisionIsTheBestPrecisionAtOrBeyondEachRecall) {
  // Relevant at ranks 1 and 4 of 2: (recall 0.5, precision 1), (1.0, 0.5).
  const auto p = interpolated_precision({"a", "b", "c", "a", "b"}, "a", 2, 11);
  ASSERT_EQ(p.size(), 11u);
  EXPECT_DOUBLE_EQ(p[0], 1.0);
  EXPECT_DOUBLE_EQ(p[5], 1.0);   // recall 0.5
  EXPECT_DOUBLE_EQ(p[6], 0.5);   // recall 0.6: only the second hit reaches it
  EXPECT_DOUBLE_EQ(p[10], 0.5);
  // A relevant model never retrieved leaves the high recall levels at 0.
  const auto q = interpolated_precision({"b", "a"}, "a", 2, 3);
  EXPECT_EQ(q, (std::vector<double>{0.5, 0.5, 0.0}));
  EXPECT_TRUE(interpolated_precision({"a"}, "a", 0).empty());
}
