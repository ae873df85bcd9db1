// The figures `search` and `suggest` print are explained in their --help (issue 32: a new user
// could not tell what relevance, score or the cards' percentages meant).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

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

// The README tells a new user what the tool needs and how its data is read (issue 32).
TEST(HelpText, ReadmeSaysWhatServeNeedsWhereClassesComeFromAndHowToUseBlender) {
  std::ifstream f(std::string(INSPIRE_SOURCE_DIR) + "/README.md");
  const std::string readme((std::istreambuf_iterator<char>(f)), {});
  ASSERT_FALSE(readme.empty());
  for (const char* s : {"run `make web` once", "A model's class is the name of the folder that holds it",
                        "becomes one \"class\" named after the pack", "## What the numbers mean", "**relevance**", "**score**",
                        "**share**", "## Blender", "docs/images/blender-panel.png", "--report FILE.html", "--up"})
    EXPECT_NE(readme.find(s), std::string::npos) << s;
  // The Blender section takes the user there in five numbered steps.
  const std::string blender = readme.substr(readme.find("## Blender"));
  for (const char* step : {"\n1. ", "\n2. ", "\n3. ", "\n4. ", "\n5. "}) EXPECT_NE(blender.find(step), std::string::npos) << step;
  EXPECT_TRUE(std::filesystem::exists(std::string(INSPIRE_SOURCE_DIR) + "/docs/images/blender-panel.png"));
}
