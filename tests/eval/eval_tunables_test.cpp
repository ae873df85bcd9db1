#include "eval/eval_tunables.h"

#include <gtest/gtest.h>

#include "core/error.h"

using namespace inspire;

// The eval binders reach the settings by their documented names and refuse the removed ones.
TEST(EvalTunables, BindsPanoramaRerankAndSegmentationKeys) {
  AnalyzeOptions analyze;
  RerankOptions rerank;
  Tunables t;
  add_tunables(t, analyze, "analyze.");
  add_tunables(t, rerank, "rerank.");
  t.set_all({"analyze.panorama.angles=32", "analyze.panorama.power=0.75", "rerank.neighbours=5",
             "rerank.weight_scale=4", "analyze.segmentation.merge.threshold=3"});
  EXPECT_EQ(analyze.panorama.angles, 32);
  EXPECT_FLOAT_EQ(analyze.panorama.power, 0.75f);
  EXPECT_EQ(rerank.neighbours, 5);
  EXPECT_FLOAT_EQ(rerank.weight_scale, 4.0f);
  EXPECT_FLOAT_EQ(analyze.segmentation.merge.threshold, 3.0f);
  EXPECT_THROW(t.set("analyze.segmentation.merge.crease_weight=1"), InputError);  // removed (issue 28)
  EXPECT_NE(t.help().find("analyze.panorama.supersampling"), std::string::npos);
  EXPECT_NE(t.help().find("rerank.raw_weight"), std::string::npos);
}

TEST(EvalTunables, SegmentationAloneUsesTheSameKeysWithoutThePrefix) {
  SegmentationOptions seg;
  Tunables t;
  add_tunables(t, seg, "");
  t.set("merge.junction_weight=100");
  EXPECT_FLOAT_EQ(seg.merge.junction_weight, 100.0f);
  EXPECT_THROW(t.set("analyze.segmentation.merge.junction_weight=1"), InputError);
}
