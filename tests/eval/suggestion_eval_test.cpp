// Part completion on real data (BRIEF.md "Suggestion"): a floor on hit@12 for a small LPSB
// subset, so a change that breaks suggestions on real shapes fails `make test`. Also bad input.
#include "eval/suggestion_eval.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/error.h"
#include "library/indexer.h"
#include "synth/generator.h"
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
  // Pinned to the figures at b9c28d7 (17 / 14 of 24, novelty 0.837), one test of margin each:
  // a change that costs more fails CI (history: docs/experiments/eval.md).
  EXPECT_GE(r.hit_at_12, 16.0 / 24) << to_json(r).dump();
  EXPECT_GE(r.hit_at_4, 13.0 / 24) << to_json(r).dump();
  EXPECT_GE(r.novelty_at_12, 0.81) << to_json(r).dump();
  std::printf("part completion on the subset: %s\n", to_json(r).dump().c_str());
}

// A library indexed from the folder gives exactly the figures of analyzing the folder (the
// same analysis, stored), and a library of another folder is refused.
TEST(SuggestionEval, StoredLibraryGivesTheSameFiguresAndMustMatchTheFolder) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("inspire_sugeval_stored_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  GenerateLibraryOptions g;
  g.classes = {"Airplane", "Chair"};
  g.models_per_class = 3;
  generate_library(dir / "data", g);
  IndexOptions io;
  io.threads = 2;
  ASSERT_EQ(index_library({dir / "data"}, dir / "lib.inspire", io).added, 6);
  SuggestionEvalOptions o;
  o.max_queries = 6;
  o.threads = 2;
  const SuggestionEvalResult analyzed = evaluate_suggestions(dir / "data", o);
  o.library = dir / "lib.inspire";
  o.per_test = true;
  const SuggestionEvalResult stored = evaluate_suggestions(dir / "data", o);
  EXPECT_EQ(stored.count, analyzed.count);
  EXPECT_GT(stored.count, 0);
  // The store keeps local signatures 8-bit companded (descriptors/local_signature.h), so the
  // correspondence scores differ slightly from those of the analysis in memory, and a close
  // call between two segments can go the other way: the figures agree to within one test's
  // hit and a few of the 12 * count suggestions.
  EXPECT_NEAR(stored.hit_at_12, analyzed.hit_at_12, 1.01 / stored.count);
  EXPECT_NEAR(stored.hit_at_4, analyzed.hit_at_4, 1.01 / stored.count);
  EXPECT_NEAR(stored.novelty_at_12, analyzed.novelty_at_12, 3.01 / (12.0 * stored.count));
  ASSERT_EQ(stored.tests.size(), static_cast<std::size_t>(stored.count));
  int missed = 0;
  for (const auto& t : stored.tests) {
    EXPECT_TRUE(t.contains("suggestions") && t.contains("miss")) << t.dump();
    // Every examined model with its segments' labels and scores relative to its best segment.
    ASSERT_TRUE(t.contains("models") && t["models"].is_array()) << t.dump();
    EXPECT_EQ(t["models"].size(), t["models_examined"].get<std::size_t>());
    for (const auto& m : t["models"])
      for (const auto& seg : m["segments"]) {
        EXPECT_FALSE(seg["label"].get<std::string>().empty());
        EXPECT_GE(seg["relative"].get<double>(), 0.0);
        EXPECT_LE(seg["relative"].get<double>(), 1.0);
      }
    missed += t["hit_rank"].get<int>() == 0 || t["hit_rank"].get<int>() > 12;
  }
  int counted = 0;
  for (const auto& [k, v] : stored.misses.items()) counted += v.get<int>();
  EXPECT_EQ(counted, missed);

  // One more model in the folder than in the library: refused, naming the cause.
  fs::path chair;
  for (const auto& e : fs::directory_iterator(dir / "data" / "Chair"))
    if (e.path().extension() == ".off") chair = e.path();
  ASSERT_FALSE(chair.empty());
  fs::copy_file(chair, dir / "data" / "Chair" / "9999.off");
  fs::copy_file(chair.parent_path() / (chair.stem().string() + "_labels.txt"), dir / "data" / "Chair" / "9999_labels.txt");
  try {
    (void)evaluate_suggestions(dir / "data", o);
    ADD_FAILURE() << "a library missing a model of the folder was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not in the library"), std::string::npos) << e.what();
  }
  // A library of models that are not in the folder: refused.
  fs::remove_all(dir / "data" / "Airplane");
  EXPECT_THROW((void)evaluate_suggestions(dir / "data", o), InputError);
  fs::remove_all(dir);
}

// Distractors (--distractors): unlabeled models join the library, are never queried, never
// right, and their share of the first 12 suggestions is reported.
TEST(SuggestionEval, DistractorsJoinTheLibraryButAreNotJudged) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("inspire_sugeval_distractors_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  GenerateLibraryOptions g;
  g.classes = {"Airplane", "Chair"};
  g.models_per_class = 3;
  generate_library(dir / "data", g);
  g.classes = {"Lamp", "Spaceship"};
  g.models_per_class = 2;
  generate_library(dir / "other", g);
  for (const auto& e : fs::recursive_directory_iterator(dir / "other"))
    if (e.path().string().ends_with("_labels.txt")) fs::remove(e.path());
  SuggestionEvalOptions o;
  o.analyze.sampling.count = 1000;
  o.max_queries = 6;
  o.threads = 2;
  const SuggestionEvalResult plain = evaluate_suggestions(dir / "data", o);
  o.distractors = {dir / "other"};
  o.per_test = true;
  const SuggestionEvalResult mixed = evaluate_suggestions(dir / "data", o);
  EXPECT_EQ(plain.library_models, 6);
  EXPECT_EQ(plain.distractor_share, 0.0);
  EXPECT_EQ(mixed.library_models, 10);
  EXPECT_EQ(mixed.distractors, 4);
  EXPECT_EQ(mixed.count, plain.count);
  EXPECT_GE(mixed.distractor_share, 0.0);
  EXPECT_LE(mixed.distractor_share, 1.0);
  int from_distractors = 0, first12 = 0;
  for (const auto& t : mixed.tests) {
    EXPECT_EQ(t["class"].get<std::string>() == "Lamp" || t["class"].get<std::string>() == "Spaceship", false);
    for (std::size_t k = 0; k < t["suggestions"].size() && k < 12; ++k) {
      const auto& s = t["suggestions"][k];
      ++first12;
      if (s["distractor"].get<bool>()) {
        ++from_distractors;
        EXPECT_FALSE(s["right"].get<bool>());
      }
    }
  }
  EXPECT_NEAR(mixed.distractor_share, first12 ? static_cast<double>(from_distractors) / first12 : 0.0, 1e-9);
  EXPECT_THROW((void)evaluate_suggestions(dir / "data", [&] {
                 SuggestionEvalOptions bad = o;
                 bad.distractors = {dir / "missing"};
                 return bad;
               }()),
               InputError);
  fs::remove_all(dir);
}
