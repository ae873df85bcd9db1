// `inspire eval correspondence` on a few real LPSB pairs (approximate search against exact
// all-pairs) and its bad input.
#include "eval/correspondence_eval.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "test_util.h"

using namespace inspire;

TEST(CorrespondenceEval, BadInputThrows) {
  EXPECT_THROW(evaluate_correspondence("/nonexistent/inspire/lpsb"), InputError);
  const auto dir = inspire::test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "LPSB data absent";
  CorrespondenceEvalOptions o;
  o.max_queries = 0;
  EXPECT_THROW(evaluate_correspondence(*dir, o), InputError);
  o.max_queries = 1;
  o.models_per_query = 0;
  EXPECT_THROW(evaluate_correspondence(*dir, o), InputError);
}

TEST(CorrespondenceEval, ApproximateAgreesWithExactOnRealPairs) {
  const auto dir = inspire::test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "LPSB data absent";
  CorrespondenceEvalOptions o;
  o.max_queries = 3;
  o.models_per_query = 2;  // one of the query's class, one of another
  o.sampling.count = 1000;
  o.threads = 1;
  const CorrespondenceEvalResult r = evaluate_correspondence(*dir, o);
  EXPECT_EQ(r.count, 6);
  EXPECT_EQ(r.failed, 0);
  // Every approximate score is an exact cor of some pair, so never above the exact maximum.
  EXPECT_GE(r.mean_rel_error, 0.0);
  EXPECT_LE(r.mean_rel_error, 0.02);
  EXPECT_GE(r.recall, 0.9);
  EXPECT_LE(r.recall, 1.0);
  EXPECT_GE(r.min_recall, 0.6);
  EXPECT_GT(r.speedup, 1.0);
  EXPECT_LE(r.max_storage_bytes, 2.0 * 1024 * 1024 / 3);  // 1000 samples: a third of the 2 MB budget
}
