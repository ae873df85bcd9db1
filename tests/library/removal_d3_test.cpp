// Removal signatures: the D3 of a shape without each of its segments, their blob round trip,
// and clear errors for damaged blobs.
#include "library/removal_d3.h"

#include <gtest/gtest.h>

#include <random>
#include <string>

#include "core/error.h"

using namespace inspire;

namespace {

// `n` samples in three blobs along x (segments 0, 1, 2 with about 60%, 30%, 10% of them), SDF
// values by blob, seeded.
struct Shape {
  SampleSet samples;
  std::vector<int> segment;
};

Shape three_blobs(int n, bool with_sdf = true) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f), pick(0.0f, 1.0f);
  Shape s;
  s.samples.P.resize(n, 3);
  s.samples.N = MatX3f::Zero(n, 3);
  s.samples.face.assign(static_cast<std::size_t>(n), 0);
  for (int i = 0; i < n; ++i) {
    const float r = pick(rng);
    const int seg = r < 0.6f ? 0 : r < 0.9f ? 1 : 2;
    const float cx = 0.2f + 0.3f * static_cast<float>(seg);
    s.samples.P.row(i) << cx + u(rng) * (seg == 0 ? 3.0f : 1.0f), 0.5f + u(rng), 0.5f + u(rng);
    s.samples.N(i, 2) = 1;
    s.segment.push_back(seg);
    if (with_sdf) s.samples.sdf.push_back(0.1f + 0.25f * static_cast<float>(seg) + 0.05f * pick(rng));
  }
  return s;
}

}  // namespace

TEST(RemovalD3, OneSignaturePerSegmentEachDifferentFromTheWholeShape) {
  const Shape s = three_blobs(1200);
  const RemovalSignatures r = removal_signatures(s.samples, s.segment);
  ASSERT_EQ(r.d3.size(), 4u);  // the whole shape, then segments 0, 1, 2
  EXPECT_EQ(r.options, RemovalOptions{});
  ASSERT_FALSE(r.d3[0].empty());
  // Segment 0 holds about 60% of the samples: above max_segment_share 0.5, so none made.
  EXPECT_TRUE(r.d3[1].empty());
  for (int k : {2, 3}) {
    ASSERT_FALSE(r.d3[static_cast<std::size_t>(k)].empty()) << k;
    const float sim = signature_similarity(r.d3[0], r.d3[static_cast<std::size_t>(k)]);
    EXPECT_GT(sim, 0.0f);
    EXPECT_LT(sim, 0.999f) << "removing a segment must change the D3";
  }
  // The entries equal removal_d3 itself.
  const Signature direct = removal_d3(s.samples, 6, &s.segment, 2);
  EXPECT_FLOAT_EQ(signature_similarity(direct, r.d3[3]), 1.0f);
}

TEST(RemovalD3, NothingIsMadeWithoutSdfOrWithAZeroStrideOrMismatchedLabels) {
  const Shape no_sdf = three_blobs(600, false);
  for (const Signature& s : removal_signatures(no_sdf.samples, no_sdf.segment).d3) EXPECT_TRUE(s.empty());
  const Shape s = three_blobs(600);
  RemovalOptions off;
  off.stride = 0;
  const RemovalSignatures r0 = removal_signatures(s.samples, s.segment, off);
  EXPECT_EQ(r0.d3.size(), 4u);
  for (const Signature& sig : r0.d3) EXPECT_TRUE(sig.empty());
  std::vector<int> short_labels(s.segment.begin(), s.segment.begin() + 10);
  for (const Signature& sig : removal_signatures(s.samples, short_labels).d3) EXPECT_TRUE(sig.empty());
  EXPECT_TRUE(removal_d3(s.samples, 100).empty()) << "6 samples are too few";
}

TEST(RemovalD3, BlobRoundTripKeepsOptionsAndSignatures) {
  const Shape s = three_blobs(900);
  RemovalOptions o;
  o.stride = 4;
  o.max_segment_share = 0.7f;
  const RemovalSignatures r = removal_signatures(s.samples, s.segment, o);
  const RemovalSignatures back = RemovalSignatures::from_bytes(r.to_bytes());
  EXPECT_EQ(back.options, o);
  ASSERT_EQ(back.d3.size(), r.d3.size());
  for (std::size_t k = 0; k < r.d3.size(); ++k) {
    ASSERT_EQ(back.d3[k].empty(), r.d3[k].empty()) << k;
    if (!r.d3[k].empty()) {
      EXPECT_FLOAT_EQ(signature_similarity(back.d3[k], r.d3[k]), 1.0f) << k;
    }
  }
  EXPECT_FALSE(back.d3[1].empty()) << "max share 0.7 admits segment 0";
}

TEST(RemovalD3, DamagedBlobsAreClearErrors) {
  const Shape s = three_blobs(600);
  const std::vector<std::uint8_t> good = removal_signatures(s.samples, s.segment).to_bytes();
  auto expect_error = [](const std::vector<std::uint8_t>& b, const std::string& what) {
    try {
      (void)RemovalSignatures::from_bytes(b);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("removal signatures blob"), std::string::npos) << e.what();
    }
  };
  expect_error({}, "empty");
  expect_error({'I', 'S', 'L', 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}, "other magic");
  std::vector<std::uint8_t> b = good;
  b[3] = 9;
  expect_error(b, "version");
  b = good;
  b.resize(b.size() - 10);
  expect_error(b, "truncated");
  b = good;
  b[16] = 0xff;  // entry count
  b[17] = 0xff;
  expect_error(b, "count");
  b = good;
  b.push_back(0);
  expect_error(b, "trailing");
  b = good;
  b[good.size() / 2] ^= 0x5a;  // inside a signature: its checksum fails
  try {
    (void)RemovalSignatures::from_bytes(b);
    ADD_FAILURE() << "accepted a corrupted signature";
  } catch (const InputError&) {
  }
}
