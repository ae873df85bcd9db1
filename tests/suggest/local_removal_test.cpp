// Local removal cue (suggest/local_removal.h) on a generated part-labeled model: a query that
// is the model's own samples without one segment gains most from removing that segment.
#include "suggest/local_removal.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "library/analyze.h"
#include "synth/generator.h"

using namespace inspire;

namespace {

struct Fixture {
  ShapeAnalysis a;
  int num_segments = 0;
  int lacking = -1;
  SampleSet query;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    AnalyzeOptions ao;
    ao.library_stages = true;
    ao.sampling.count = 1500;
    x.a = analyze_mesh(generate_model(generator_classes().front(), 0, 2010, nullptr), ao);
    const auto& seg = x.a.segments.sample_segment;
    for (int s : seg) x.num_segments = std::max(x.num_segments, s + 1);
    std::vector<int> count(static_cast<std::size_t>(x.num_segments), 0);
    for (int s : seg)
      if (s >= 0) ++count[static_cast<std::size_t>(s)];
    for (int s = 0; s < x.num_segments && x.lacking < 0; ++s) {
      const double share = static_cast<double>(count[static_cast<std::size_t>(s)]) / static_cast<double>(seg.size());
      if (share > 0.05 && share < 0.3) x.lacking = s;
    }
    std::vector<int> keep;
    for (int i = 0; i < x.a.samples.size(); ++i)
      if (seg[static_cast<std::size_t>(i)] != x.lacking) keep.push_back(i);
    x.query.P.resize(static_cast<Eigen::Index>(keep.size()), 3);
    x.query.N.resize(static_cast<Eigen::Index>(keep.size()), 3);
    for (std::size_t k = 0; k < keep.size(); ++k) {
      x.query.P.row(static_cast<Eigen::Index>(k)) = x.a.samples.P.row(keep[k]);
      x.query.N.row(static_cast<Eigen::Index>(k)) = x.a.samples.N.row(keep[k]);
      x.query.sdf.push_back(x.a.samples.sdf[static_cast<std::size_t>(keep[k])]);
      x.query.face.push_back(x.a.samples.face[static_cast<std::size_t>(keep[k])]);
    }
    return x;
  }();
  return f;
}

}  // namespace

TEST(LocalRemoval, GainIsLargestForTheSegmentTheQueryLacks) {
  const Fixture& f = fixture();
  ASSERT_GE(f.lacking, 0);
  const LocalSignatureOptions lo;
  const CorrespondenceIndex query(compute_local_signatures(f.query, lo).signatures);
  LocalRemovalOptions o;
  o.stride = 1;  // the model's samples without the segment are the query's samples
  o.probe_stride = 1;
  std::vector<int> segments;
  for (int s = 0; s < f.num_segments; ++s) segments.push_back(s);
  const std::vector<float> gain = local_removal_gains(f.a.samples, f.a.segments.sample_segment, segments, query, lo, o);
  ASSERT_EQ(gain.size(), segments.size());
  const float lacking = gain[static_cast<std::size_t>(f.lacking)];
  EXPECT_GT(lacking, 0.01f);
  EXPECT_LE(lacking, 1.0f);
  for (std::size_t k = 0; k < segments.size(); ++k)
    if (segments[k] != f.lacking) {
      EXPECT_LT(gain[k], lacking) << "segment " << segments[k];
    }
  // On a subsample (the model side only), with every context sample a probe or fewer of them
  // (the default), the lacking segment still wins.
  o.stride = 4;
  for (const int probe_stride : {1, 2, 3}) {
    o.probe_stride = probe_stride;
    const std::vector<float> sub = local_removal_gains(f.a.samples, f.a.segments.sample_segment, segments, query, lo, o);
    EXPECT_GT(sub[static_cast<std::size_t>(f.lacking)], 0.0f) << "probe stride " << probe_stride;
    for (std::size_t k = 0; k < segments.size(); ++k)
      if (segments[k] != f.lacking) {
        EXPECT_LT(sub[k], sub[static_cast<std::size_t>(f.lacking)]) << "segment " << segments[k] << ", probe stride " << probe_stride;
      }
  }
  // More probes than samples: only the first sample probes; no probe outside a segment: no gain.
  o.probe_stride = 1 << 20;
  const int first = f.a.segments.sample_segment.front();
  ASSERT_GE(first, 0);
  const std::vector<float> one = local_removal_gains(f.a.samples, f.a.segments.sample_segment, segments, query, lo, o);
  EXPECT_EQ(one[static_cast<std::size_t>(first)], 0.0f);
}

TEST(LocalRemoval, NothingToTestGivesZeroGains) {
  const Fixture& f = fixture();
  const LocalSignatureOptions lo;
  const CorrespondenceIndex query(compute_local_signatures(f.query, lo).signatures);
  EXPECT_TRUE(local_removal_gains(f.a.samples, f.a.segments.sample_segment, {}, query, lo).empty());
  // A segment number no sample has, and labels that are not one per sample.
  for (float g : local_removal_gains(f.a.samples, f.a.segments.sample_segment, {999}, query, lo)) EXPECT_EQ(g, 0.0f);
  for (float g : local_removal_gains(f.a.samples, {0, 1}, {0}, query, lo)) EXPECT_EQ(g, 0.0f);
  // Samples without SDF values (not analyzed): nothing is made.
  SampleSet bare = f.a.samples;
  bare.sdf.clear();
  for (float g : local_removal_gains(bare, f.a.segments.sample_segment, {0}, query, lo)) EXPECT_EQ(g, 0.0f);
}
