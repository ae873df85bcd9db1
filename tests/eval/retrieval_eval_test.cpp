// Small real-data check of retrieval quality (BRIEF.md): a few models per class of the
// labeled library, leave-one-out. The floors sit below the measured figures so that a real
// regression fails CI, not noise.
#include "eval/retrieval_eval.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "test_util.h"

using namespace inspire;

TEST(RetrievalEval, SmallRealDataAboveFloorAndAheadOfD2) {
  const auto dir = test::lpsb_subset(5);
  if (!dir) GTEST_SKIP() << "../shared/data/lpsb-dev.tar.zst is absent";
  RetrievalEvalOptions o;
  o.threads = 2;
  const RetrievalEvalResult r = evaluate_retrieval(*dir, std::nullopt, o);
  std::printf("retrieval on 5 per class: %s\n", to_json(r).dump().c_str());
  EXPECT_EQ(r.library_models, 95);
  EXPECT_EQ(r.failed, 0);
  EXPECT_EQ(r.d3.count, 95);
  // Pinned near the figures at b9c28d7 (nn 0.863, ft 0.682; docs/experiments/eval.md).
  EXPECT_GE(r.d3.nn, 0.84);
  EXPECT_GE(r.d3.ft, 0.66);
  EXPECT_GT(r.d3.nn, r.d2.nn);
  EXPECT_GT(r.d3.ft, r.d2.ft);
  EXPECT_GT(r.compare_us, 0);
}

TEST(RetrievalEval, SeparateQueryFolderAndBadFolders) {
  const auto lib = test::lpsb_subset(3);
  if (!lib) GTEST_SKIP() << "../shared/data/lpsb-dev.tar.zst is absent";
  RetrievalEvalOptions o;
  o.threads = 2;
  o.max_queries = 10;
  const RetrievalEvalResult r = evaluate_retrieval(*lib, *lib, o);
  EXPECT_EQ(r.d3.count, 10);
  // Every query is in the library too, so its own copy comes first.
  EXPECT_DOUBLE_EQ(r.d3.nn, 1.0);
  EXPECT_THROW(evaluate_retrieval("/nonexistent/folder", std::nullopt, o), InputError);
  const auto empty = std::filesystem::temp_directory_path() / "inspire_empty_eval";
  std::filesystem::create_directories(empty / "Class");
  EXPECT_THROW(evaluate_retrieval(empty, std::nullopt, o), InputError);
}
