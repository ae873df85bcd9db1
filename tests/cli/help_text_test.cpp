// The figures `search` and `suggest` print are explained in their --help (issue 32: a new user
// could not tell what relevance, score or the cards' percentages meant).
#include <gtest/gtest.h>

#include "cli_util.h"

namespace {
inspire::test::RunResult help(const std::string& cmd) {
  return inspire::test::run_inspire_in(inspire::test::process_dir("inspire_help_text_test"), cmd + " --help");
}
}  // namespace

TEST(HelpText, SearchExplainsItsColumns) {
  const auto r = help("search");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* s : {"rank = place in the diversified list", "relevance = the model's rank by relevance alone",
                        "similarity = D3 (or D2) signature similarity"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s << "\n" << r.out;
}

TEST(HelpText, SuggestExplainsScoreShareAndModelRank) {
  const auto r = help("suggest");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* s : {"score = how much of this part the shape already has", "share = the part's share of its source model's surface",
                        "model_rank = its model's place in the retrieval list", "novelty = 1 -"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s << "\n" << r.out;
}
