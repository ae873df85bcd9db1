// Label-free part completion (eval/completion_eval.h): shell groups, the fill measure, and the
// whole evaluation on a tiny generated library (its models are soups of closed part shells),
// with and without part labels, analyzed and stored.
#include "eval/completion_eval.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/error.h"
#include "library/indexer.h"
#include "synth/generator.h"
#include "test_util.h"

using namespace inspire;
namespace fs = std::filesystem;

namespace {

// A hull box, two wing boxes mirrored across x = 0, a fin on top and a tiny antenna.
Mesh toy_ship() {
  using test::make_box;
  Mesh m = make_box(Vec3(-0.5f, -0.3f, -2), Vec3(0.5f, 0.3f, 2));
  m = test::merge(m, make_box(Vec3(0.6f, -0.05f, -0.5f), Vec3(2.5f, 0.05f, 0.5f)));
  m = test::merge(m, make_box(Vec3(-2.5f, -0.05f, -0.5f), Vec3(-0.6f, 0.05f, 0.5f)));
  m = test::merge(m, make_box(Vec3(-0.05f, 0.4f, 1.0f), Vec3(0.05f, 1.2f, 1.8f)));
  return m;
}

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("inspire_completion_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

}  // namespace

TEST(CompletionEval, ShellGroupsPairMirrorImages) {
  const Mesh m = toy_ship();
  const std::vector<std::vector<int>> groups = shell_groups(m, 0.02f);
  // Hull, the two wings together, the fin (on the mirror plane: its own image).
  ASSERT_EQ(groups.size(), 3u);
  EXPECT_EQ(groups[0].size(), 12u);
  EXPECT_EQ(groups[1].size(), 24u);
  EXPECT_EQ(groups[2].size(), 12u);
  int faces = 0;
  for (const auto& g : groups) {
    faces += static_cast<int>(g.size());
    EXPECT_TRUE(std::is_sorted(g.begin(), g.end()));
  }
  EXPECT_EQ(faces, m.num_faces());
  // A wing moved out of place is no longer the other's mirror image.
  Mesh off = m;
  for (int v = 16; v < 24; ++v) off.V(v, 2) += 1.0f;
  EXPECT_EQ(shell_groups(off, 0.02f).size(), 4u);
}

TEST(CompletionEval, FillCoverageMeasuresBothWays) {
  const Mesh box = test::make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  const FillCoverage same = fill_coverage(box, box, 0.05f, 200);
  EXPECT_GT(same.of_cut, 0.99f);
  EXPECT_GT(same.of_placed, 0.99f);
  Mesh far = box;
  far.V.col(0).array() += 5.0f;
  const FillCoverage none = fill_coverage(box, far, 0.05f, 200);
  EXPECT_EQ(none.of_cut, 0.0f);
  EXPECT_EQ(none.of_placed, 0.0f);
  // A placed part twice the cut's length covers all of the cut, and about half of it lies on it.
  const Mesh longer = test::make_box(Vec3(0, 0, 0), Vec3(2, 1, 1));
  const FillCoverage half = fill_coverage(box, longer, 0.05f, 400);
  EXPECT_GT(half.of_cut, 0.75f);
  EXPECT_GT(half.of_placed, 0.3f);
  EXPECT_LT(half.of_placed, 0.75f);
  EXPECT_EQ(fill_coverage(Mesh(), box, 0.05f, 100).of_cut, 0.0f);
}

TEST(CompletionEval, MissingFolderThrows) {
  EXPECT_THROW((void)evaluate_completion("/nonexistent/inspire/shapes", {}), InputError);
  const fs::path empty = temp_dir("empty");
  fs::create_directories(empty / "Chair");
  EXPECT_THROW((void)evaluate_completion(empty, {}), InputError);
  fs::remove_all(empty);
}

// The generator's models are soups of closed part shells: labeled, each test cuts a labeled
// part; with the labels removed, a shell group. With the cut model kept in the library, its own
// part comes back and is placed where it was cut.
TEST(CompletionEval, GeneratedLibraryLabeledShellsAndStored) {
  const fs::path dir = temp_dir("gen");
  GenerateLibraryOptions g;
  g.classes = {"Airplane", "Chair"};
  g.models_per_class = 3;
  g.write_segmentations = false;
  generate_library(dir / "data", g);
  CompletionEvalOptions o;
  o.analyze.sampling.count = 1000;
  o.threads = 2;
  o.max_queries = 4;
  o.per_test = true;
  const CompletionEvalResult labeled = evaluate_completion(dir / "data", o);
  EXPECT_EQ(labeled.library_models, 6);
  EXPECT_EQ(labeled.count, 4);
  EXPECT_EQ(labeled.labeled_tests, 4);
  for (double v : {labeled.fill_at_4, labeled.fill_at_12, labeled.confident_share, labeled.same_class_share}) {
    EXPECT_GE(v, 0.0);
    EXPECT_LE(v, 1.0);
  }
  EXPECT_LE(labeled.fill_at_4, labeled.fill_at_12);
  EXPECT_GT(labeled.mean_suggestions, 0.0);
  EXPECT_EQ(labeled.halves["even"]["count"].get<int>() + labeled.halves["odd"]["count"].get<int>(), labeled.count);
  ASSERT_EQ(labeled.tests.size(), 4u);
  for (const auto& t : labeled.tests) {
    EXPECT_LE(t["page"].size(), 12u);
    EXPECT_GE(t["share"].get<double>(), 0.02);
    EXPECT_LE(t["share"].get<double>(), 0.5);
  }

  // Without labels: shell groups (the generator's parts are closed shells).
  for (const auto& e : fs::recursive_directory_iterator(dir / "data"))
    if (e.path().string().ends_with("_labels.txt")) fs::remove(e.path());
  o.keep_model = true;
  const CompletionEvalResult shells = evaluate_completion(dir / "data", o);
  EXPECT_EQ(shells.count, 4);
  EXPECT_EQ(shells.labeled_tests, 0);
  for (const auto& t : shells.tests) {
    EXPECT_EQ(t["part"].get<std::string>(), "shells");
    EXPECT_LE(t["share"].get<double>(), 0.3);
  }
  EXPECT_GE(shells.fill_at_12, 0.5) << to_json(shells).dump();

  // The same folder indexed: the stored library is used; a library of other models is refused.
  IndexOptions io;
  io.threads = 2;
  io.analyze.sampling.count = 1000;
  ASSERT_EQ(index_library({dir / "data"}, dir / "lib.inspire", io).added, 6);
  o.library = dir / "lib.inspire";
  o.max_queries = 2;
  const CompletionEvalResult stored = evaluate_completion(dir / "data", o);
  EXPECT_EQ(stored.count, 2);
  EXPECT_EQ(stored.index_s_per_model, 0.0);
  fs::remove_all(dir / "data" / "Airplane");
  EXPECT_THROW((void)evaluate_completion(dir / "data", o), InputError);
  fs::remove_all(dir);
}
