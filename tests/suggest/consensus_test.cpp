// Cross-model consensus: subsampling, the model-to-model segment affinity (on generated
// part-labeled models), the blend of novelty across models, and the library's kept pairs.
#include "suggest/consensus.h"

#include <gtest/gtest.h>

#include <memory>

#include "core/error.h"
#include "library/analyze.h"
#include "suggest/segment_signature.h"
#include "suggest/suggestion_library.h"
#include "synth/generator.h"

using namespace inspire;

namespace {

struct Analyzed {
  ShapeAnalysis a;
  int segments = 0;
};

Analyzed analyzed(const std::string& cls, int index) {
  AnalyzeOptions ao;
  ao.library_stages = true;
  ao.sampling.count = 1200;
  Analyzed r;
  r.a = analyze_mesh(generate_model(cls, index, 2010), ao);
  for (int s : r.a.segments.sample_segment) r.segments = std::max(r.segments, s + 1);
  return r;
}

const std::vector<Analyzed>& models() {
  static const std::vector<Analyzed> m = {analyzed("Airplane", 0), analyzed("Airplane", 1), analyzed("Lamp", 0)};
  return m;
}

ConsensusSamples samples_of(const Analyzed& m, int stride) {
  return consensus_samples(m.a.local, m.a.segments.sample_segment, m.segments, stride);
}

}  // namespace

TEST(Consensus, SamplesTakeEveryStrideThRowWithItsSegment) {
  const Analyzed& m = models()[0];
  const ConsensusSamples c = samples_of(m, 5);
  ASSERT_EQ(c.local.size(), (m.a.local.size() + 4) / 5);
  ASSERT_EQ(c.segment.size(), static_cast<std::size_t>(c.local.size()));
  EXPECT_EQ(c.num_segments, m.segments);
  for (int k = 0; k < c.local.size(); ++k) {
    EXPECT_EQ(c.segment[static_cast<std::size_t>(k)], m.a.segments.sample_segment[static_cast<std::size_t>(5 * k)]);
    EXPECT_TRUE(std::equal(c.local.row(k), c.local.row(k) + c.local.stride(), m.a.local.row(5 * k)));
  }
  EXPECT_EQ(samples_of(m, 0).local.size(), m.a.local.size());  // stride < 1 is 1
  std::vector<int> short_labels(m.a.segments.sample_segment.begin(), m.a.segments.sample_segment.end() - 1);
  EXPECT_THROW(consensus_samples(m.a.local, short_labels, m.segments, 4), InputError);
}

TEST(Consensus, AModelCorrespondsToItselfSegmentBySegment) {
  const Analyzed& m = models()[0];
  ASSERT_GE(m.segments, 3);
  const ConsensusSamples c = samples_of(m, 4);
  const SegmentAffinity self = segment_affinity(c, c);
  ASSERT_EQ(self.rows, m.segments);
  ASSERT_EQ(self.cols, m.segments + 1);
  EXPECT_GT(self.agreement, 0.99f);  // every sample finds itself
  for (int s = 0; s < self.rows; ++s) {
    float sum = 0;
    for (int t = 0; t < self.cols; ++t) sum += self.at(s, t);
    EXPECT_NEAR(sum, 1.0f, 1e-4f) << s;
    EXPECT_GT(self.at(s, s), 0.99f) << s;
  }
  // Another airplane agrees less than the model with itself, a lamp less than the airplane.
  const ConsensusSamples other = samples_of(models()[1], 4);
  const ConsensusSamples cup = samples_of(models()[2], 4);
  const SegmentAffinity ab = segment_affinity(c, other), ac = segment_affinity(c, cup);
  EXPECT_LT(ab.agreement, self.agreement);
  EXPECT_LT(ac.agreement, ab.agreement);
  EXPECT_EQ(ab.cols, models()[1].segments + 1);
  EXPECT_EQ(segment_affinity(c, ConsensusSamples{}).agreement, 0.0f);  // nothing to match: empty tally
}

TEST(Consensus, OnePassGivesBothDirectionsOfAPair) {
  // Different sample counts, so rows and columns cannot be confused.
  const ConsensusSamples a = samples_of(models()[0], 4), b = samples_of(models()[2], 5);
  ASSERT_NE(a.local.size(), b.local.size());
  const SegmentAffinityPair both = segment_affinities(a, b);
  const SegmentAffinity ab = segment_affinity(a, b), ba = segment_affinity(b, a);
  EXPECT_EQ(both.ab.rows, ab.rows);
  EXPECT_EQ(both.ab.cols, ab.cols);
  EXPECT_EQ(both.ba.rows, ba.rows);
  EXPECT_EQ(both.ba.cols, ba.cols);
  ASSERT_EQ(both.ab.share.size(), ab.share.size());
  ASSERT_EQ(both.ba.share.size(), ba.share.size());
  for (std::size_t i = 0; i < ab.share.size(); ++i) EXPECT_NEAR(both.ab.share[i], ab.share[i], 1e-6f) << i;
  for (std::size_t i = 0; i < ba.share.size(); ++i) EXPECT_NEAR(both.ba.share[i], ba.share[i], 1e-6f) << i;
  EXPECT_NEAR(both.ab.agreement, ab.agreement, 1e-6f);
  EXPECT_NEAR(both.ba.agreement, ba.agreement, 1e-6f);
  EXPECT_NE(both.ab.agreement, both.ba.agreement);  // the directions differ
  const SegmentAffinityPair none = segment_affinities(a, ConsensusSamples{});
  EXPECT_EQ(none.ab.agreement, 0.0f);
  EXPECT_EQ(none.ab.rows, a.num_segments);
}

namespace {

// Affinity of a model of `rows` segments to one of `cols` segments, segment s mapping wholly
// onto map[s].
SegmentAffinity mapping(int rows, int cols, const std::vector<int>& map, float agreement) {
  SegmentAffinity a;
  a.rows = rows;
  a.cols = cols + 1;
  a.agreement = agreement;
  a.share.assign(static_cast<std::size_t>(rows * (cols + 1)), 0.0f);
  for (int s = 0; s < rows; ++s)
    if (map[static_cast<std::size_t>(s)] >= 0) a.share[static_cast<std::size_t>(s * (cols + 1) + map[static_cast<std::size_t>(s)])] = 1.0f;
  return a;
}

}  // namespace

TEST(Consensus, NoveltyIsBlendedWithTheCounterpartsInOtherModels) {
  // Three models of two segments each (0 the body, 1 a part): in model 0 the part looks as
  // present as the body (noise), in models 1 and 2 their counterparts of it look missing.
  const std::vector<std::vector<float>> novelty = {{0.0f, 0.1f}, {0.0f, 2.0f}, {0.0f, 1.0f}};
  const SegmentAffinity same = mapping(2, 2, {0, 1}, 0.8f);
  ConsensusOptions o;
  o.weight = 0.5f;
  o.agreement_power = 1;
  o.min_agreement = 0;
  o.min_partners = 0;
  auto all = [&](int, int) { return &same; };
  const auto out = consensus_novelty(novelty, all, o);
  EXPECT_NEAR(out[0][1], 0.5f * 0.1f + 0.5f * 1.5f, 1e-5f);  // the partners' mean
  EXPECT_NEAR(out[0][0], 0.0f, 1e-6f);
  EXPECT_NEAR(out[1][1], 0.5f * 2.0f + 0.5f * 0.55f, 1e-5f);
  EXPECT_GT(out[0][1], out[0][0]);

  // Fewer partners than min_partners (each model here has two): its own novelty.
  ConsensusOptions few = o;
  few.min_partners = 3;
  EXPECT_EQ(consensus_novelty(novelty, all, few), novelty);
  few.min_partners = 2;
  EXPECT_EQ(consensus_novelty(novelty, all, few), out);

  // Weight 0, or no partners: the model's own novelty.
  ConsensusOptions off = o;
  off.weight = 0;
  EXPECT_EQ(consensus_novelty(novelty, all, off), novelty);
  EXPECT_EQ(consensus_novelty(novelty, [](int, int) { return static_cast<const SegmentAffinity*>(nullptr); }, o), novelty);

  // A partner that agrees more counts more: model 1 agreeing 0.9, model 2 0.3, power 8.
  const SegmentAffinity close = mapping(2, 2, {0, 1}, 0.9f), far = mapping(2, 2, {0, 1}, 0.3f);
  o.agreement_power = 8;
  o.min_agreement = 0;
  auto close_and_far = [&](int a, int b) { return a == 0 && b == 2 ? &far : &close; };
  const auto weighted = consensus_novelty(novelty, close_and_far, o);
  EXPECT_GT(weighted[0][1], 0.5f * 0.1f + 0.5f * 1.9f);
  EXPECT_LT(weighted[0][1], 0.5f * 0.1f + 0.5f * 2.0f);
  // A partner agreeing less than min_agreement does not count at all.
  o.min_agreement = 0.5f;
  EXPECT_NEAR(consensus_novelty(novelty, close_and_far, o)[0][1], 0.5f * 0.1f + 0.5f * 2.0f, 1e-6f);

  // A segment that maps onto a partner's samples outside any segment takes novelty 0 from it;
  // one no partner sees (an empty row) keeps its own.
  const SegmentAffinity to_none = mapping(2, 2, {2, -1}, 0.8f);
  const auto unseen = consensus_novelty(novelty, [&](int, int) { return &to_none; }, o);
  EXPECT_NEAR(unseen[0][1], 0.1f, 1e-6f);
  EXPECT_NEAR(unseen[1][0], 0.0f, 1e-6f);
  // A malformed affinity (other segment counts) is ignored, not read out of bounds.
  const SegmentAffinity wrong = mapping(3, 2, {0, 1, 1}, 0.8f);
  EXPECT_EQ(consensus_novelty(novelty, [&](int, int) { return &wrong; }, o), novelty);
}

TEST(Consensus, ShapeWeightingFavoursCounterpartsOfTheSameShape) {
  // Model A's segment 0 lands half in B's segment 0 (a shape like it) and half in B's segment 1
  // (another shape); its segment 1 lands wholly outside B's segments.
  const Analyzed& m = models()[0];
  const std::vector<Signature> own = segment_signatures(m.a.samples, m.a.segments.sample_segment, m.segments);
  ASSERT_GE(own.size(), 2u);
  int other = -1;  // the segment least like segment 0
  float least = 2;
  for (int s = 1; s < m.segments; ++s) {
    const float sim = signature_similarity(own[0], own[static_cast<std::size_t>(s)]);
    if (sim < least) least = sim, other = s;
  }
  ASSERT_LT(least, 0.95f);
  const std::vector<Signature> a = {own[0], own[0]}, b = {own[0], own[static_cast<std::size_t>(other)]};
  SegmentAffinity af;
  af.rows = 2;
  af.cols = 3;
  af.agreement = 0.7f;
  af.share = {0.5f, 0.5f, 0.0f, 0.0f, 0.0f, 1.0f};
  const SegmentAffinity w = shape_weighted(af, a, b, 2);
  EXPECT_EQ(w.agreement, af.agreement);
  EXPECT_NEAR(w.at(0, 0) + w.at(0, 1) + w.at(0, 2), 1.0f, 1e-5f);
  EXPECT_GT(w.at(0, 0), w.at(0, 1));
  EXPECT_NEAR(w.at(0, 0) / w.at(0, 1), 1.0f / (least * least), 1e-3f);
  EXPECT_EQ(w.at(1, 2), 1.0f);  // outside B's segments: not weighted
  // A higher power favours the like shape more; power 0 or shapes of other counts change nothing.
  EXPECT_GT(shape_weighted(af, a, b, 4).at(0, 0), w.at(0, 0));
  EXPECT_EQ(shape_weighted(af, a, b, 0).share, af.share);
  EXPECT_EQ(shape_weighted(af, {own[0]}, b, 2).share, af.share);
  // A segment without a shape counts as half alike.
  const SegmentAffinity blank = shape_weighted(af, a, {own[0], Signature()}, 1);
  EXPECT_NEAR(blank.at(0, 0) / blank.at(0, 1), 2.0f, 1e-3f);
}

TEST(Consensus, TheLibraryKeepsEachPairOnce) {
  std::vector<ModelRecord> records;
  std::vector<Signature> d3, d2;
  std::vector<SuggestionModel> ms;
  for (int k = 0; k < 3; ++k) {
    const Analyzed& m = models()[static_cast<std::size_t>(k)];
    ModelRecord rec;
    rec.id = k + 1;
    rec.path = "m" + std::to_string(k);
    records.push_back(rec);
    d3.push_back(m.a.d3);
    d2.push_back(m.a.d2);
    SuggestionModel sm;
    sm.samples = m.a.samples;
    sm.local = m.a.local;
    sm.face_segment = m.a.segments.face_segment;
    sm.sample_segment = m.a.segments.sample_segment;
    if (k == 2) {  // a model without segments
      sm.face_segment.clear();
      sm.sample_segment.clear();
    }
    finish_segment_stats(sm);
    ms.push_back(std::move(sm));
  }
  const SuggestionLibrary lib(LibraryIndex::from_signatures(records, d3, d2), std::move(ms));
  const auto first = lib.affinity(0, 1, 6);
  ASSERT_NE(first, nullptr);
  EXPECT_EQ(lib.affinity(0, 1, 6), first);  // kept
  EXPECT_NE(lib.affinity(0, 1, 3), first);  // another stride is another pair
  const auto back = lib.affinity(1, 0, 6);  // made with (0, 1) and kept
  EXPECT_NE(back, first);
  EXPECT_EQ(lib.affinity(1, 0, 6), back);
  const SegmentAffinity reverse = segment_affinity(samples_of(models()[1], 6), samples_of(models()[0], 6));
  ASSERT_EQ(back->share.size(), reverse.share.size());
  for (std::size_t i = 0; i < reverse.share.size(); ++i) EXPECT_NEAR(back->share[i], reverse.share[i], 1e-6f) << i;
  const SegmentAffinity direct = segment_affinity(samples_of(models()[0], 6), samples_of(models()[1], 6));
  EXPECT_EQ(first->share, direct.share);
  EXPECT_FLOAT_EQ(first->agreement, direct.agreement);
  EXPECT_EQ(lib.affinity(0, 2, 6), nullptr);  // no segments: no affinity
  // Segment shapes are made once per model, the same as segment_signatures'.
  const std::vector<Signature>& shapes = lib.segment_shapes(0);
  ASSERT_EQ(static_cast<int>(shapes.size()), models()[0].segments);
  EXPECT_EQ(&lib.segment_shapes(0), &shapes);
  const std::vector<Signature> direct_shapes =
      segment_signatures(models()[0].a.samples, models()[0].a.segments.sample_segment, models()[0].segments);
  for (int s = 0; s < models()[0].segments; ++s)
    EXPECT_EQ(signature_similarity(shapes[static_cast<std::size_t>(s)], direct_shapes[static_cast<std::size_t>(s)]), 1.0f) << s;
  EXPECT_TRUE(lib.segment_shapes(2).empty());  // no segments
  // Shape-weighted pairs are kept apart from the unweighted ones, both directions weighted.
  const auto weighted = lib.affinity(0, 1, 6, 6.0f);
  ASSERT_NE(weighted, nullptr);
  EXPECT_NE(weighted, first);
  EXPECT_EQ(lib.affinity(0, 1, 6, 6.0f), weighted);
  EXPECT_EQ(lib.affinity(0, 1, 6, 0.0f), first);
  const SegmentAffinity expect_ab = shape_weighted(*first, lib.segment_shapes(0), lib.segment_shapes(1), 6.0f);
  const SegmentAffinity expect_ba = shape_weighted(*back, lib.segment_shapes(1), lib.segment_shapes(0), 6.0f);
  EXPECT_EQ(weighted->share, expect_ab.share);
  EXPECT_NE(weighted->share, first->share);
  EXPECT_EQ(lib.affinity(1, 0, 6, 6.0f)->share, expect_ba.share);
}
