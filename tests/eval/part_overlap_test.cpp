#include "eval/part_overlap.h"

#include <gtest/gtest.h>

#include "core/error.h"

using namespace inspire;

namespace {
const std::vector<float> kUnit(8, 1.0f);  // eight faces of equal area
}

TEST(PartOverlap, IdenticalSegmentationMatchesEveryPart) {
  const std::vector<int> parts = {0, 0, 1, 1, 2, 2, 2, 2};
  const std::vector<int> segs = {5, 5, 3, 3, 9, 9, 9, 9};  // other ids, same partition
  const PartOverlapResult r = part_overlap(segs, parts, kUnit);
  EXPECT_EQ(r.parts, 3);
  EXPECT_DOUBLE_EQ(r.mean_iou, 1.0);
  EXPECT_DOUBLE_EQ(r.recall, 1.0);
}

TEST(PartOverlap, MergedSmallPartsAreNotMatched) {
  // Parts 0 and 1 (two faces each) merged into one segment: each has IoU 2/4 = 0.5 with it; the
  // large part is kept whole.
  const std::vector<int> parts = {0, 0, 1, 1, 2, 2, 2, 2};
  const std::vector<int> merged = {0, 0, 0, 0, 1, 1, 1, 1};
  PartOverlapResult r = part_overlap(merged, parts, kUnit);
  EXPECT_EQ(r.parts, 3);
  EXPECT_NEAR(r.mean_iou, (0.5 + 0.5 + 1.0) / 3, 1e-12);
  EXPECT_NEAR(r.recall, 1.0, 1e-12);  // IoU 0.5 reaches the default match_iou
  PartOverlapOptions strict;
  strict.match_iou = 0.6;
  r = part_overlap(merged, parts, kUnit, strict);
  EXPECT_NEAR(r.recall, 1.0 / 3, 1e-12);
  // Everything in one segment: every part's IoU is its share of the whole.
  const std::vector<int> one(8, 0);
  r = part_overlap(one, parts, kUnit);
  EXPECT_NEAR(r.mean_iou, (0.25 + 0.25 + 0.5) / 3, 1e-12);
  EXPECT_NEAR(r.recall, 1.0 / 3, 1e-12);
}

TEST(PartOverlap, MissedPartsAreToldMergedOrSplit) {
  // Ten faces: part 0 (one face) lies inside segment 0 with parts 1's four faces (too few
  // segments); part 2 (five faces) is cut over three segments (too many).
  const std::vector<float> area(10, 1.0f);
  const std::vector<int> parts = {0, 1, 1, 1, 1, 2, 2, 2, 2, 2};
  const std::vector<int> segs = {0, 0, 0, 0, 0, 1, 1, 2, 2, 3};
  PartOverlapResult r = part_overlap(segs, parts, area);
  ASSERT_EQ(r.parts, 3);
  EXPECT_NEAR(r.recall, 1.0 / 3, 1e-12);  // part 1: IoU 4/5
  EXPECT_NEAR(r.merged, 1.0 / 3, 1e-12);  // part 0: IoU 1/5, all of it in segment 0
  EXPECT_NEAR(r.split, 1.0 / 3, 1e-12);   // part 2: at most 2 of its 5 faces in one segment
  EXPECT_LE(r.recall + r.merged + r.split, 1.0 + 1e-12);
  // A part half in one segment that is too large for it is neither: it straddles a boundary.
  const std::vector<int> parts2 = {0, 0, 1, 1, 1, 1, 1, 1, 1, 1};
  const std::vector<int> segs2 = {0, 1, 1, 1, 1, 1, 1, 1, 1, 1};
  r = part_overlap(segs2, parts2, area);
  ASSERT_EQ(r.parts, 2);
  EXPECT_DOUBLE_EQ(r.recall, 1.0);  // part 0: IoU 1/2 with segment 0; part 1: 8/9 with segment 1
  PartOverlapOptions strict;
  strict.match_iou = 0.6;
  r = part_overlap(segs2, parts2, area, strict);
  EXPECT_NEAR(r.recall, 0.5, 1e-12);
  EXPECT_EQ(r.merged, 0.0);
  EXPECT_EQ(r.split, 0.0);  // exactly split_coverage in one segment: not split either
  // The same identical partition as above has nothing missed.
  r = part_overlap(parts, parts, area);
  EXPECT_EQ(r.merged, 0.0);
  EXPECT_EQ(r.split, 0.0);
}

TEST(PartOverlap, AreasWeighAndTinyPartsAreSkipped) {
  const std::vector<int> parts = {0, 0, 1, 1};
  const std::vector<int> segs = {0, 1, 1, 1};  // face 1 (part 0) went to part 1's segment
  // Face 1 is tiny: part 0 is still almost all in segment 0.
  const std::vector<float> area = {1.0f, 0.01f, 1.0f, 1.0f};
  PartOverlapResult r = part_overlap(segs, parts, area);
  EXPECT_EQ(r.parts, 2);
  EXPECT_GT(r.mean_iou, 0.98);
  EXPECT_DOUBLE_EQ(r.recall, 1.0);
  // A part below min_part_share of the area does not count.
  PartOverlapOptions o;
  o.min_part_share = 0.4;
  r = part_overlap(segs, {0, 1, 1, 1}, {0.1, 1.0, 1.0, 1.0}, o);
  EXPECT_EQ(r.parts, 1);
  // Faces outside any segment (negative id) belong to none: the part is only partly covered.
  r = part_overlap({-1, -1, 1, 1}, parts, {1.0, 1.0, 1.0, 1.0});
  EXPECT_EQ(r.parts, 2);
  EXPECT_DOUBLE_EQ(r.mean_iou, 0.5);  // part 0 has no segment, part 1 is matched exactly
}

TEST(PartOverlap, BadInputIsAnError) {
  EXPECT_THROW(part_overlap({0, 1}, {0}, {1.0, 1.0}), InputError);
  EXPECT_THROW(part_overlap({0}, {0}, {}), InputError);
  const PartOverlapResult r = part_overlap({}, {}, {});
  EXPECT_EQ(r.parts, 0);
  EXPECT_EQ(r.mean_iou, 0.0);
  const PartOverlapResult z = part_overlap({0, 0}, {0, 0}, {0.0, 0.0});  // no area
  EXPECT_EQ(z.parts, 0);
}
