// Small real-data check of retrieval quality (BRIEF.md): a few models per class of the
// labeled library, leave-one-out. The floors sit below the measured figures so that a real
// regression fails CI, not noise.
#include "eval/retrieval_eval.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>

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
  EXPECT_EQ(r.searched.all.count, 95);
  EXPECT_EQ(r.searched.even.count + r.searched.odd.count, 95);
  EXPECT_EQ(r.panorama.all.count, 95);
  // D3 alone pinned near the figures at b9c28d7 (nn 0.863, ft 0.682; docs/experiments/eval.md);
  // the fused ranking near its figures at issue 29 (nn 0.832, ft 0.716: 3 first hits fewer than
  // D3 on these 95, while the whole LPSB gains, docs/experiments/descriptors.md#panorama-and-fusion).
  EXPECT_GE(r.d3.all.nn, 0.84);
  EXPECT_GE(r.d3.all.ft, 0.66);
  EXPECT_GE(r.searched.all.nn, 0.81);
  EXPECT_GE(r.searched.all.ft, 0.69);
  EXPECT_GT(r.d3.all.nn, r.d2.all.nn);
  EXPECT_GT(r.d3.all.ft, r.d2.all.ft);
  EXPECT_GT(r.compare_us, 0);
  EXPECT_GT(r.panorama_compare_us, 0);
  EXPECT_GT(r.bytes_per_model["panorama"].get<double>(), 0);
}

TEST(RetrievalEval, SeparateQueryFolderAndBadFolders) {
  const auto lib = test::lpsb_subset(3);
  if (!lib) GTEST_SKIP() << "../shared/data/lpsb-dev.tar.zst is absent";
  RetrievalEvalOptions o;
  o.threads = 2;
  o.max_queries = 10;
  const RetrievalEvalResult r = evaluate_retrieval(*lib, *lib, o);
  EXPECT_EQ(r.searched.all.count, 10);
  // Every query is in the library too, so its own copy comes first.
  EXPECT_DOUBLE_EQ(r.searched.all.nn, 1.0);
  EXPECT_DOUBLE_EQ(r.panorama.all.nn, 1.0);
  EXPECT_THROW(evaluate_retrieval("/nonexistent/folder", std::nullopt, o), InputError);
  const auto empty = std::filesystem::temp_directory_path() / "inspire_empty_eval";
  std::filesystem::create_directories(empty / "Class");
  EXPECT_THROW(evaluate_retrieval(empty, std::nullopt, o), InputError);
}

// The broad collection's floor (issue 29): 10 of its 69 classes, the first 6 models of each by
// name, leave-one-out. The library's ranking must stay ahead of D3 alone there. Pinned near the
// figures at issue 29 (nn 0.933, ft 0.713; D3 alone 0.717 / 0.517), about 3 queries of margin.
TEST(RetrievalEval, BroadSubsetAboveFloorAndAheadOfD3) {
  namespace fs = std::filesystem;
  const fs::path shapes = fs::path(INSPIRE_BINARY_DIR) / "data" / "shapes";
  if (!fs::is_directory(shapes)) GTEST_SKIP() << "build/data/shapes is absent (make data)";
  const fs::path dir = fs::temp_directory_path() / ("inspire_broad_subset_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  for (const char* cls : {"Jet", "Helicopter", "Car", "NonWheelChair", "Humanoid", "PlantIndoors", "Sword", "Guitar",
                          "Bottle", "House"}) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(shapes / cls)) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    ASSERT_GE(files.size(), 6u) << cls;
    fs::create_directories(dir / cls);
    for (int k = 0; k < 6; ++k) fs::create_symlink(files[static_cast<std::size_t>(k)], dir / cls / files[static_cast<std::size_t>(k)].filename());
  }
  RetrievalEvalOptions o;
  o.threads = 2;
  const RetrievalEvalResult r = evaluate_retrieval(dir, std::nullopt, o);
  fs::remove_all(dir);
  std::printf("retrieval on the broad subset: %s\n", to_json(r).dump().c_str());
  EXPECT_EQ(r.library_models, 60);
  EXPECT_EQ(r.failed, 0);
  EXPECT_GE(r.searched.all.nn, 0.88);
  EXPECT_GE(r.searched.all.ft, 0.67);
  EXPECT_GT(r.searched.all.ft, r.d3.all.ft);
  EXPECT_GT(r.panorama.all.ft, r.d2.all.ft);
}
