// Part completion on real data (BRIEF.md "Suggestion"): a floor on hit@12 for a small LPSB
// subset, so a change that breaks suggestions on real shapes fails `make test`. Also bad input.
#include "eval/suggestion_eval.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/error.h"
#include "test_util.h"

using namespace inspire;

TEST(SuggestionEval, MissingOrEmptyFolderThrows) {
  EXPECT_THROW(evaluate_suggestions("/nonexistent/inspire/lpsb", {}), InputError);
  const auto empty = std::filesystem::temp_directory_path() / ("inspire_sugeval_empty_" + std::to_string(::getpid()));
  std::filesystem::create_directories(empty / "Chair");
  EXPECT_THROW(evaluate_suggestions(empty, {}), InputError);
  std::filesystem::remove_all(empty);
}

TEST(SuggestionEval, PartCompletionFloorOnAnLpsbSubset) {
  // 3 models per class (57 models; each query has 2 of its class left in the library), 1000
  // samples per shape to stay within a few minutes on one core (about 80 s here), 24 tests
  // spread over the classes.
  const auto dir = inspire::test::lpsb_subset(3);
  if (!dir) GTEST_SKIP() << "LPSB data absent";
  SuggestionEvalOptions o;
  o.analyze.sampling.count = 1000;
  o.max_queries = 24;
  o.threads = 1;
  const SuggestionEvalResult r = evaluate_suggestions(*dir, o);
  std::filesystem::remove_all(*dir);
  EXPECT_EQ(r.library_models, 57);
  EXPECT_EQ(r.count, 24);
  for (double v : {r.hit_at_4, r.hit_at_12, r.novelty_at_12, r.purity}) {
    EXPECT_GE(v, 0.0);
    EXPECT_LE(v, 1.0);
  }
  EXPECT_LE(r.hit_at_4, r.hit_at_12);
  EXPECT_GT(r.mean_suggestions, 0.0);
  EXPECT_GT(r.purity, 0.6);
  // Measured 2026-12-14 with the defaults: hit@12 0.583 (14 of 24), hit@4 0.458, novelty@12
  // 0.80, purity 0.92. The floor is 9 of 24, well below that.
  constexpr double kFloor = 0.35;
  EXPECT_GE(r.hit_at_12, kFloor) << to_json(r).dump();
  std::printf("part completion on the subset: %s\n", to_json(r).dump().c_str());
}
