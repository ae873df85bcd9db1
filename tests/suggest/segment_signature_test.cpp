// Segment shapes: one D3 per segment, invariant to the segment's size and place, telling a rod
// from a ball; segments without samples and stray labels.
#include "suggest/segment_signature.h"

#include <gtest/gtest.h>

#include "sampling/sample_surface.h"
#include "test_util.h"

using namespace inspire;

TEST(SegmentSignature, OneShapePerSegmentBySizeAndPlaceIndependentOfBoth) {
  // Segment 0: a rod; 1: a ball; 2: the rod twice as large, elsewhere; 3: no samples.
  const Mesh rod = test::make_box({0, 0, 0}, {4, 0.5f, 0.5f});
  const Mesh ball = test::make_sphere({0, 3, 0}, 1.0f, 3);
  const Mesh big_rod = test::make_box({0, -6, 0}, {8, -5, 1});
  const Mesh all = test::merge(test::merge(rod, ball), big_rod);
  SampleSurfaceOptions so;
  so.count = 3000;
  so.seed = 7;
  SampleSet s = sample_surface(all, so);
  s.sdf.assign(static_cast<std::size_t>(s.size()), 0.5f);
  const int rod_faces = rod.num_faces(), ball_faces = ball.num_faces();
  std::vector<int> label(static_cast<std::size_t>(s.size()));
  for (int i = 0; i < s.size(); ++i) {
    const int f = s.face[static_cast<std::size_t>(i)];
    label[static_cast<std::size_t>(i)] = f < rod_faces ? 0 : f < rod_faces + ball_faces ? 1 : 2;
  }
  label[0] = -1;  // belongs to no segment
  label[1] = 9;   // out of range: no segment either
  const std::vector<Signature> shapes = segment_signatures(s, label, 4);
  ASSERT_EQ(shapes.size(), 4u);
  for (int k = 0; k < 3; ++k) ASSERT_FALSE(shapes[static_cast<std::size_t>(k)].empty()) << k;
  EXPECT_TRUE(shapes[3].empty());  // fewer than 2 samples
  const float same = signature_similarity(shapes[0], shapes[2]);
  const float other = signature_similarity(shapes[0], shapes[1]);
  EXPECT_GT(same, 0.9f);
  EXPECT_LT(other, same - 0.1f);
  EXPECT_NEAR(signature_similarity(shapes[1], shapes[1]), 1.0f, 1e-6f);
  EXPECT_TRUE(segment_signatures(s, label, 0).empty());
  // Labels shorter than the samples: the unlabeled samples belong to no segment.
  std::vector<int> short_label(label.begin(), label.begin() + 10);
  EXPECT_EQ(segment_signatures(s, short_label, 4).size(), 4u);
}
