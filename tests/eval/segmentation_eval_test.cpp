// Real-data floor for segmentation quality (BRIEF.md): the first 3 models of every class of the
// labeled library, Rand Index error against the human segmentations and the part labels. The
// ceilings sit a safe margin above the measured figures so that a real regression fails
// `make test`, not noise.
#include "eval/segmentation_eval.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <fstream>

#include "core/error.h"
#include "test_util.h"

using namespace inspire;

TEST(SegmentationEval, SmallRealDataBelowCeiling) {
  const auto dir = test::lpsb_subset(3);
  if (!dir) GTEST_SKIP() << "../shared/data/lpsb-dev.tar.zst is absent";
  SegmentationEvalOptions o;
  o.threads = 2;
  const SegmentationEvalResult r = evaluate_segmentation(*dir, o);
  std::printf("segmentation on 3 per class: %s\n", to_json(r).dump().c_str());
  EXPECT_EQ(r.count, 57);
  EXPECT_EQ(r.failed, 0);
  // Measured 0.112 and 0.083 (3 per class; 0.114 and 0.086 before the branch split at 0.06 with
  // the merge at 3.5); 0.118-0.120 and 0.092-0.093 before the face transfer's boundary term went
  // from 1 to 40.
  EXPECT_LE(r.rand_index_error, 0.125);
  EXPECT_LE(r.rand_index_error_labels, 0.10);
  // Part level (eval/part_overlap.h), measured 0.740 mean best IoU and 0.793 of the label pieces
  // matched at IoU 0.5, 0.098 missed inside a larger segment and 0.062 split (3 per class).
  EXPECT_GE(r.part_iou_labels, 0.69);
  EXPECT_GE(r.part_recall_labels, 0.75);
  EXPECT_LE(r.part_recall_labels, 1.0);
  EXPECT_GE(r.part_merged_labels, 0.0);
  EXPECT_GE(r.part_split_labels, 0.0);
  EXPECT_LE(r.part_recall_labels + r.part_merged_labels + r.part_split_labels, 1.0 + 1e-9);
  EXPECT_GT(r.rand_index_error, 0.0);
  EXPECT_EQ(r.per_class.size(), 19u);
  for (const auto& [cls, v] : r.per_class.items()) {
    EXPECT_EQ(v["count"].get<int>(), 3) << cls;
    EXPECT_LT(v["rand_index_error"].get<double>(), 0.45) << cls;  // no class collapses
  }
  EXPECT_GT(r.segments_per_model, 3.0);  // neither one segment per model...
  EXPECT_LT(r.segments_per_model, 20.0);  // ...nor shattered
  EXPECT_GT(r.seconds_per_model, 0.0);
}

TEST(SegmentationEval, ReadersAndBadFolders) {
  const auto dir = test::lpsb_subset(1);
  if (!dir) GTEST_SKIP() << "../shared/data/lpsb-dev.tar.zst is absent";
  SegmentationEvalOptions o;
  o.threads = 2;
  o.max_queries = 2;
  const SegmentationEvalResult r = evaluate_segmentation(*dir, o);
  EXPECT_EQ(r.count, 2);
  const nlohmann::json j = to_json(r, true);
  EXPECT_EQ(j["models"].size(), 2u);
  for (const char* k : {"rand_index_error", "rand_index_error_labels", "seconds_per_model", "segments_per_model", "count"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_THROW(evaluate_segmentation("/nonexistent/folder", o), InputError);
  const auto tmp = std::filesystem::temp_directory_path() / ("inspire_seg_eval_" + std::to_string(::getpid()));
  std::filesystem::remove_all(tmp);
  std::filesystem::create_directories(tmp / "Class");
  EXPECT_THROW(evaluate_segmentation(tmp, o), InputError);  // no meshes with references
  // A mesh whose .seg has the wrong length counts as failed, not as a crash.
  {
    std::ofstream(tmp / "Class" / "1.off") << "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 1 3\n";
    std::filesystem::create_directories(tmp / "Class" / "1_seg");
    std::ofstream(tmp / "Class" / "1_seg" / "1.seg") << "0\n0\n1\n";
  }
  const SegmentationEvalResult bad = evaluate_segmentation(tmp, o);
  EXPECT_EQ(bad.failed, 1);
  EXPECT_EQ(bad.count, 0);
  ASSERT_EQ(bad.errors.size(), 1u);
  EXPECT_NE(bad.errors[0].find("1.seg"), std::string::npos);
  EXPECT_THROW(read_human_segmentations(tmp / "Class" / "1.off", 2), InputError);
  EXPECT_EQ(read_human_segmentations(tmp / "Class" / "1.off", 3).size(), 1u);
  std::filesystem::remove_all(tmp);
}

TEST(SegmentationEval, LabelPiecesSplitsDisconnectedCopiesOfALabel) {
  // Two separate triangles with one label, and a third touching the first with another.
  Mesh m;
  m.V.resize(7, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 5, 5, 5, 6, 5, 5, 5, 6, 5, 1, 1, 0;
  m.F.resize(3, 3);
  m.F << 0, 1, 2, 3, 4, 5, 1, 6, 2;
  const std::vector<int> p = label_pieces(m, {7, 7, 8});
  EXPECT_NE(p[0], p[1]);
  EXPECT_NE(p[0], p[2]);
  EXPECT_THROW(label_pieces(m, {1, 2}), InputError);
}
