#include "descriptors/histogram_pyramid.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>
#include <stdexcept>

#include "core/error.h"

namespace inspire {
namespace {

double sum(const std::vector<float>& v) { return std::accumulate(v.begin(), v.end(), 0.0); }

// A random symmetric res^3 cube (full storage, index (a*res + b)*res + d), sparse-ish and
// concentrated like a real D3.
std::vector<float> random_symmetric_cube(int res, std::mt19937& rng, float sparsity = 0.6f) {
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<float> h(static_cast<size_t>(res * res * res), 0);
  for (int a = 0; a < res; ++a)
    for (int b = a; b < res; ++b)
      for (int d = 0; d < res; ++d) {
        const float v = u(rng) < sparsity ? 0.0f : std::pow(u(rng), 3.0f);
        h[static_cast<size_t>((a * res + b) * res + d)] = v;
        h[static_cast<size_t>((b * res + a) * res + d)] = v;
      }
  return h;
}

std::vector<float> fold(const std::vector<float>& full, int res) {
  std::vector<float> f(histogram_level_size(HistogramLayout::kSymmetricCube, res), 0);
  for (int a = 0; a < res; ++a)
    for (int b = 0; b < res; ++b)
      for (int d = 0; d < res; ++d)
        f[static_cast<size_t>(symmetric_row_index(a, b, res) * res + d)] += full[static_cast<size_t>((a * res + b) * res + d)];
  return f;
}

HistogramPyramid random_cube_pyramid(int res, std::mt19937& rng) {
  return make_pyramid(HistogramLayout::kSymmetricCube, res,
                      fold(random_symmetric_cube(res, rng, res > 4 ? 0.6f : 0.0f), res));
}

HistogramPyramid random_line_pyramid(int res, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<float> h(static_cast<size_t>(res));
  for (float& v : h) v = u(rng);
  return make_pyramid(HistogramLayout::kLine, res, h);
}

TEST(GaussianSplat, PaperSigmaRule) {
  const double s = gaussian_sigma_for_own_bin_mass(0.5);
  EXPECT_NEAR(s, 0.7413, 5e-4);
  EXPECT_NEAR(std::erf(0.5 / (s * std::sqrt(2.0))), 0.5, 1e-9);
  EXPECT_LT(gaussian_sigma_for_own_bin_mass(0.8), s);  // more mass in own bin: narrower
  EXPECT_THROW(gaussian_sigma_for_own_bin_mass(0.0), InputError);
  EXPECT_THROW(gaussian_sigma_for_own_bin_mass(1.0), InputError);
}

TEST(GaussianSplat, WeightsSumToOneAndStayInRange) {
  const double sigma = gaussian_sigma_for_own_bin_mass(0.5);
  double w[5];
  // Centred on a bin centre: about half in the own bin (renormalized over +-2 bins).
  int first = gaussian_splat(10.5, sigma, 2, 32, w);
  EXPECT_EQ(first, 8);
  EXPECT_NEAR(w[2], 0.5, 0.01);
  EXPECT_NEAR(w[1], w[3], 1e-12);
  EXPECT_NEAR(w[0] + w[1] + w[2] + w[3] + w[4], 1.0, 1e-12);
  for (double pos : {0.0, 0.2, 0.99, 1.5, 17.3, 31.0, 31.99, 32.0, 40.0, -3.0}) {
    first = gaussian_splat(pos, sigma, 2, 32, w);
    double s = 0;
    for (int t = 0; t < 5; ++t) {
      EXPECT_GE(w[t], 0);
      if (first + t < 0 || first + t >= 32) {
        EXPECT_EQ(w[t], 0) << pos;
      }
      s += w[t];
    }
    EXPECT_NEAR(s, 1.0, 1e-12) << pos;
  }
  // Off-centre values put more weight on the nearer neighbour.
  first = gaussian_splat(10.9, sigma, 2, 32, w);
  EXPECT_GT(w[3], w[1]);
  // sigma 0: a hard bin.
  first = gaussian_splat(3.7, 0.0, 2, 32, w);
  EXPECT_EQ(first + 2, 3);
  EXPECT_EQ(w[2], 1.0);
}

TEST(HistogramPyramid, LevelsSumToOneAndHaveTheRightSizes) {
  std::mt19937 rng(1);
  const HistogramPyramid p = random_cube_pyramid(16, rng);
  ASSERT_EQ(p.num_levels(), 5);
  for (int l = 0; l < p.num_levels(); ++l) {
    const int res = 16 >> l;
    EXPECT_EQ(p.levels[static_cast<size_t>(l)].size(), static_cast<size_t>(res * res * (res + 1) / 2));
    EXPECT_NEAR(sum(p.levels[static_cast<size_t>(l)]), 1.0, 1e-5);
    for (float v : p.levels[static_cast<size_t>(l)]) EXPECT_GE(v, 0);
  }
  const HistogramPyramid q = random_line_pyramid(64, rng);
  ASSERT_EQ(q.num_levels(), 7);
  for (const auto& lv : q.levels) EXPECT_NEAR(sum(lv), 1.0, 1e-5);
  EXPECT_EQ(q.levels.back().size(), 1u);
}

TEST(HistogramPyramid, FoldedStorageMatchesTheFullSymmetricCube) {
  std::mt19937 rng(2);
  const int res = 8;
  std::vector<float> fa = random_symmetric_cube(res, rng), fb = random_symmetric_cube(res, rng);
  const double ta = sum(fa), tb = sum(fb);
  for (float& v : fa) v = static_cast<float>(v / ta);
  for (float& v : fb) v = static_cast<float>(v / tb);
  // Intersection on the full cube equals intersection on the folded rows.
  double full = 0;
  for (size_t i = 0; i < fa.size(); ++i) full += std::min(fa[i], fb[i]);
  const HistogramPyramid pa = make_pyramid(HistogramLayout::kSymmetricCube, res, fold(fa, res));
  const HistogramPyramid pb = make_pyramid(HistogramLayout::kSymmetricCube, res, fold(fb, res));
  EXPECT_NEAR(histogram_intersection(pa.levels[0], pb.levels[0]), full, 1e-5);
  // Coarsening the folded rows equals folding the coarsened full cube.
  const int cr = res / 2;
  std::vector<float> coarse(static_cast<size_t>(cr * cr * cr), 0);
  for (int a = 0; a < res; ++a)
    for (int b = 0; b < res; ++b)
      for (int d = 0; d < res; ++d)
        coarse[static_cast<size_t>(((a / 2) * cr + b / 2) * cr + d / 2)] += fa[static_cast<size_t>((a * res + b) * res + d)];
  const std::vector<float> folded = fold(coarse, cr);
  ASSERT_EQ(folded.size(), pa.levels[1].size());
  for (size_t i = 0; i < folded.size(); ++i) EXPECT_NEAR(folded[i], pa.levels[1][i], 1e-6);
}

TEST(HistogramPyramid, RejectsBadInput) {
  EXPECT_THROW(make_pyramid(HistogramLayout::kLine, 6, std::vector<float>(6, 1)), InputError);
  EXPECT_THROW(make_pyramid(HistogramLayout::kLine, 8, std::vector<float>(7, 1)), InputError);
  EXPECT_THROW(make_pyramid(HistogramLayout::kLine, 8, std::vector<float>(8, 0)), InputError);
  std::vector<float> neg(8, 1);
  neg[3] = -1;
  EXPECT_THROW(make_pyramid(HistogramLayout::kLine, 8, neg), InputError);
  neg[3] = NAN;
  EXPECT_THROW(make_pyramid(HistogramLayout::kLine, 8, neg), InputError);
}

TEST(PyramidSimilarity, IdentitySymmetryRange) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 5; ++trial) {
    const HistogramPyramid a = random_cube_pyramid(16, rng), b = random_cube_pyramid(16, rng);
    EXPECT_NEAR(pyramid_similarity(a, a), 1.0f, 1e-6);
    const float ab = pyramid_similarity(a, b), ba = pyramid_similarity(b, a);
    EXPECT_FLOAT_EQ(ab, ba);
    EXPECT_GT(ab, 0.0f);
    EXPECT_LT(ab, 0.999f);
  }
}

TEST(PyramidSimilarity, CoarseLevelsRewardNearMisses) {
  // Two line histograms one bin apart: disjoint at level 0, overlapping when coarser.
  std::vector<float> a(32, 0), b(32, 0), c(32, 0);
  a[10] = 1;
  b[11] = 1;  // near miss (same level-1 bin)
  c[25] = 1;  // far
  const HistogramPyramid pa = make_pyramid(HistogramLayout::kLine, 32, a);
  const HistogramPyramid pb = make_pyramid(HistogramLayout::kLine, 32, b);
  const HistogramPyramid pc = make_pyramid(HistogramLayout::kLine, 32, c);
  EXPECT_EQ(histogram_intersection(pa.levels[0], pb.levels[0]), 0.0f);
  const float near = pyramid_similarity(pa, pb), far = pyramid_similarity(pa, pc);
  EXPECT_GT(near, far);
  EXPECT_GT(far, 0.0f);  // the single top bin always matches
  // Exact value: levels 1..5 match for `near` (weights 1/2 + ... + 1/32 of 63/32).
  EXPECT_NEAR(near, (0.5 + 0.25 + 0.125 + 0.0625 + 0.03125) / (63.0 / 32.0), 1e-6);
  // Only the finest level weighted: the near miss scores 0.
  PyramidMatchOptions fine;
  fine.level_weights = {1.0f};
  EXPECT_EQ(pyramid_similarity(pa, pb, fine), 0.0f);
}

TEST(PyramidSimilarity, Weights) {
  const std::vector<float> gd = grauman_darrell_weights(6);
  ASSERT_EQ(gd.size(), 6u);
  EXPECT_NEAR(std::accumulate(gd.begin(), gd.end(), 0.0), 1.0, 1e-6);
  EXPECT_FLOAT_EQ(gd[0], 0.5f);
  EXPECT_FLOAT_EQ(gd[5], 1.0f / 32);
  const std::vector<float> w = pyramid_level_weights(4, {});
  EXPECT_FLOAT_EQ(w[3], 0.125f);
  PyramidMatchOptions zero;
  zero.level_weights = {0, 0, 0};
  EXPECT_THROW(pyramid_level_weights(3, zero), InputError);
  PyramidMatchOptions neg;
  neg.level_weights = {1, -1};
  EXPECT_THROW(pyramid_level_weights(2, neg), InputError);
  std::mt19937 rng(4);
  const HistogramPyramid a = random_cube_pyramid(8, rng), b = random_line_pyramid(8, rng);
  EXPECT_THROW(pyramid_similarity(a, b), InputError);
}

TEST(Signature, QuantizedCompareAgreesWithFloat) {
  std::mt19937 rng(5);
  std::vector<HistogramPyramid> ps;
  for (int i = 0; i < 6; ++i) ps.push_back(random_cube_pyramid(32, rng));
  std::vector<Signature> ss;
  for (const auto& p : ps) ss.push_back(Signature::quantize(p));
  for (size_t i = 0; i < ps.size(); ++i) {
    EXPECT_FLOAT_EQ(signature_similarity(ss[i], ss[i]), 1.0f);
    for (size_t j = 0; j < ps.size(); ++j) {
      const float f = pyramid_similarity(ps[i], ps[j]);
      const float q = signature_similarity(ss[i], ss[j]);
      EXPECT_NEAR(q, f, 2e-4) << i << " " << j;
      EXPECT_FLOAT_EQ(q, signature_similarity(ss[j], ss[i]));
      EXPECT_GE(q, 0.0f);
      EXPECT_LE(q, 1.0f);
    }
  }
  // Also with explicit weights and for lines.
  PyramidMatchOptions gd;
  gd.level_weights = grauman_darrell_weights(6);
  EXPECT_NEAR(signature_similarity(ss[0], ss[1], gd), pyramid_similarity(ps[0], ps[1], gd), 2e-4);
  const HistogramPyramid la = random_line_pyramid(64, rng), lb = random_line_pyramid(64, rng);
  EXPECT_NEAR(signature_similarity(Signature::quantize(la), Signature::quantize(lb)), pyramid_similarity(la, lb), 1e-4);
  // Dequantized values are close to the originals.
  const HistogramPyramid back = ss[0].dequantize();
  double err = 0;
  for (size_t k = 0; k < back.levels[0].size(); ++k) err += std::abs(back.levels[0][k] - ps[0].levels[0][k]);
  EXPECT_LT(err, 1e-2);
  // Line and cube signatures are not comparable.
  EXPECT_THROW(signature_similarity(ss[0], Signature::quantize(la)), InputError);
  EXPECT_THROW(signature_similarity(ss[0], Signature()), InputError);
}

TEST(Signature, SaturationIsGraceful) {
  // All mass in one bin saturates level 0 (cap 1/8) but stays comparable and identical -> 1.
  std::vector<float> h(histogram_level_size(HistogramLayout::kSymmetricCube, 8), 0);
  h[5] = 1;
  const Signature s = Signature::quantize(make_pyramid(HistogramLayout::kSymmetricCube, 8, h));
  EXPECT_EQ(s.data()[5], 65535);
  EXPECT_FLOAT_EQ(signature_similarity(s, s), 1.0f);
  EXPECT_THROW(Signature::quantize(HistogramPyramid{}), InputError);
}

TEST(Signature, SerializationRoundTrip) {
  std::mt19937 rng(6);
  for (int res : {32, 4, 1}) {
    const Signature s = Signature::quantize(random_cube_pyramid(res, rng));
    const std::vector<std::uint8_t> blob = s.to_bytes();
    const Signature t = Signature::from_bytes(blob);
    ASSERT_TRUE(s.compatible(t));
    ASSERT_EQ(s.padded_size(), t.padded_size());
    for (size_t i = 0; i < s.padded_size(); ++i) ASSERT_EQ(s.data()[i], t.data()[i]);
    for (int l = 0; l < s.num_levels(); ++l) EXPECT_EQ(s.level_total(l), t.level_total(l));
    EXPECT_FLOAT_EQ(signature_similarity(s, t), 1.0f);
    EXPECT_EQ(t.to_bytes(), blob);
  }
  const Signature line = Signature::quantize(random_line_pyramid(64, rng));
  const Signature line2 = Signature::from_bytes(line.to_bytes());
  EXPECT_EQ(line2.layout(), HistogramLayout::kLine);
  EXPECT_EQ(line2.base_bins(), 64);
  EXPECT_FLOAT_EQ(signature_similarity(line, line2), 1.0f);
  // The row bitmap keeps blobs of sparse histograms small.
  std::vector<float> h(histogram_level_size(HistogramLayout::kSymmetricCube, 32), 0);
  h[100] = 1;
  const std::vector<std::uint8_t> sparse = Signature::quantize(make_pyramid(HistogramLayout::kSymmetricCube, 32, h)).to_bytes();
  EXPECT_LT(sparse.size(), 400u);
}

TEST(Signature, MalformedBlobsThrowInputError) {
  std::mt19937 rng(7);
  const std::vector<std::uint8_t> blob = Signature::quantize(random_cube_pyramid(8, rng)).to_bytes();
  EXPECT_THROW(Signature::from_bytes(nullptr, 0), InputError);
  EXPECT_THROW(Signature::from_bytes(std::vector<std::uint8_t>{}), InputError);
  for (size_t cut : {size_t{1}, size_t{8}, size_t{11}, size_t{20}, blob.size() / 2, blob.size() - 1}) {
    std::vector<std::uint8_t> b(blob.begin(), blob.begin() + static_cast<std::ptrdiff_t>(cut));
    EXPECT_THROW(Signature::from_bytes(b), InputError) << cut;
  }
  for (size_t pos = 0; pos < blob.size(); pos += 7) {  // any flipped byte is caught
    std::vector<std::uint8_t> b = blob;
    b[pos] ^= 0x5A;
    EXPECT_THROW(Signature::from_bytes(b), InputError) << pos;
  }
  std::vector<std::uint8_t> extra = blob;
  extra.push_back(0);
  EXPECT_THROW(Signature::from_bytes(extra), InputError);
  std::vector<std::uint8_t> garbage(500, 0x41);
  EXPECT_THROW(Signature::from_bytes(garbage), InputError);
  EXPECT_THROW(Signature().to_bytes(), InputError);
}

TEST(SignatureIndex, ScanAgreesWithPairwiseCompare) {
  std::mt19937 rng(8);
  std::vector<Signature> lib;
  for (int i = 0; i < 20; ++i) lib.push_back(Signature::quantize(random_cube_pyramid(32, rng)));
  SignatureIndex index;
  for (int i = 0; i < 20; ++i) EXPECT_EQ(index.add(lib[static_cast<size_t>(i)]), i);
  EXPECT_THROW(index.scan(lib[0]), std::logic_error);
  index.commit();
  EXPECT_TRUE(index.committed());
  EXPECT_EQ(index.size(), 20);
  EXPECT_THROW(index.add(lib[0]), std::logic_error);
  PyramidMatchOptions gd;
  gd.level_weights = grauman_darrell_weights(6);
  for (const PyramidMatchOptions& opt : {PyramidMatchOptions{}, gd}) {
    for (int qi : {0, 7, 19}) {
      const std::vector<float> s = index.scan(lib[static_cast<size_t>(qi)], opt);
      ASSERT_EQ(s.size(), 20u);
      for (int i = 0; i < 20; ++i) EXPECT_NEAR(s[static_cast<size_t>(i)], signature_similarity(lib[static_cast<size_t>(qi)], lib[static_cast<size_t>(i)], opt), 1e-6);
      EXPECT_NEAR(s[static_cast<size_t>(qi)], 1.0f, 1e-6);
    }
  }
  // Incompatible signatures are refused.
  const Signature line = Signature::quantize(random_line_pyramid(64, rng));
  EXPECT_THROW(index.scan(line), InputError);
  SignatureIndex other;
  other.add(lib[0]);
  EXPECT_THROW(other.add(line), InputError);
  QuantizeOptions cap;
  cap.base_cap = 0.5f;
  EXPECT_THROW(other.add(Signature::quantize(random_cube_pyramid(32, rng), cap)), InputError);
  EXPECT_THROW(other.add(Signature()), InputError);
  SignatureIndex empty;
  empty.commit();
  EXPECT_TRUE(empty.scan(lib[0]).empty());
}

TEST(SignatureIndex, SparseRecordsScanExactly) {
  // Real D3 histograms occupy few SDF rows; build such pyramids (a random band of rows, some
  // rows entirely empty) and check the row-sparse index gives exactly the dense compare.
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<Signature> lib;
  for (int i = 0; i < 15; ++i) {
    std::vector<float> h(histogram_level_size(HistogramLayout::kSymmetricCube, 32), 0);
    const int lo = static_cast<int>(u(rng) * 8), hi = lo + 2 + static_cast<int>(u(rng) * 10);
    for (int a = lo; a < hi; ++a)
      for (int b = a; b < hi; ++b) {
        if (u(rng) < 0.3f) continue;  // empty row
        for (int d = 0; d < 32; ++d)
          if (u(rng) < 0.5f) h[static_cast<size_t>(symmetric_row_index(a, b, 32) * 32 + d)] = u(rng);
      }
    lib.push_back(Signature::quantize(make_pyramid(HistogramLayout::kSymmetricCube, 32, h)));
  }
  SignatureIndex index;
  for (const Signature& s : lib) index.add(s);
  index.commit();
  EXPECT_LT(index.memory_bytes(), 15u * 39000u / 2);  // far below dense storage
  for (size_t qi = 0; qi < lib.size(); qi += 4) {
    const std::vector<float> s = index.scan(lib[qi]);
    for (size_t i = 0; i < lib.size(); ++i) EXPECT_FLOAT_EQ(s[i], signature_similarity(lib[qi], lib[i])) << qi << " " << i;
  }
  PyramidMatchOptions coarse_only;
  coarse_only.level_weights = {0, 0, 1, 1};
  const std::vector<float> c = index.scan(lib[1], coarse_only);
  for (size_t i = 0; i < lib.size(); ++i) EXPECT_FLOAT_EQ(c[i], signature_similarity(lib[1], lib[i], coarse_only));
}

// ---- Channels --------------------------------------------------------------------------------

// `shares.size()` random cube histograms of resolution res stored side by side, channel c of
// mass shares[c] (shares sum to 1).
std::vector<float> random_channels(int res, const std::vector<double>& shares, std::mt19937& rng,
                                   std::vector<HistogramPyramid>* singles) {
  std::vector<float> all;
  for (double share : shares) {
    const HistogramPyramid p = random_cube_pyramid(res, rng);
    if (singles) singles->push_back(p);
    for (float v : p.levels[0]) all.push_back(static_cast<float>(v * share));
  }
  return all;
}

TEST(HistogramPyramid, ChannelsCoarsenSeparately) {
  std::mt19937 rng(21);
  const std::vector<double> shares = {0.25, 0.75};
  std::vector<HistogramPyramid> sa, sb;
  const HistogramPyramid a = make_pyramid(HistogramLayout::kSymmetricCube, 16, random_channels(16, shares, rng, &sa), 2);
  const HistogramPyramid b = make_pyramid(HistogramLayout::kSymmetricCube, 16, random_channels(16, shares, rng, &sb), 2);
  ASSERT_EQ(a.channels, 2);
  ASSERT_EQ(a.num_levels(), 5);
  for (int l = 0; l < a.num_levels(); ++l) {
    const size_t n = histogram_level_size(HistogramLayout::kSymmetricCube, 16 >> l);
    ASSERT_EQ(a.levels[static_cast<size_t>(l)].size(), 2 * n);
    EXPECT_NEAR(sum(a.levels[static_cast<size_t>(l)]), 1.0, 1e-5);
    for (int c = 0; c < 2; ++c)
      for (size_t k = 0; k < n; ++k)
        ASSERT_NEAR(a.levels[static_cast<size_t>(l)][c * n + k], shares[static_cast<size_t>(c)] * sa[static_cast<size_t>(c)].levels[static_cast<size_t>(l)][k], 1e-6)
            << l << " " << c << " " << k;
  }
  // The intersection over both channels is the share-weighted mean of the channels' ones.
  const double expect = 0.25 * pyramid_similarity(sa[0], sb[0]) + 0.75 * pyramid_similarity(sa[1], sb[1]);
  EXPECT_NEAR(pyramid_similarity(a, b), expect, 1e-5);
  // Sizes and channel counts are checked.
  EXPECT_THROW(make_pyramid(HistogramLayout::kSymmetricCube, 16, random_channels(16, shares, rng, nullptr), 3), InputError);
  EXPECT_THROW(make_pyramid(HistogramLayout::kLine, 8, std::vector<float>(8, 1), 0), InputError);
  EXPECT_THROW(make_pyramid(HistogramLayout::kLine, 8, std::vector<float>(65 * 8, 1), 65), InputError);
  const HistogramPyramid one = random_cube_pyramid(16, rng);
  EXPECT_THROW(pyramid_similarity(a, one), InputError);
}

std::uint32_t test_fnv1a(const std::vector<std::uint8_t>& v) {
  std::uint32_t h = 2166136261u;
  for (std::uint8_t c : v) {
    h ^= c;
    h *= 16777619u;
  }
  return h;
}

TEST(Signature, ChannelsRoundTripAndVersion1Blobs) {
  std::mt19937 rng(22);
  const HistogramPyramid p =
      make_pyramid(HistogramLayout::kSymmetricCube, 32, random_channels(32, {0.5, 0.3, 0.2}, rng, nullptr), 3);
  const Signature s = Signature::quantize(p);
  EXPECT_EQ(s.channels(), 3);
  EXPECT_EQ(s.level_size(0), 3 * histogram_level_size(HistogramLayout::kSymmetricCube, 32));
  const std::vector<std::uint8_t> blob = s.to_bytes();
  const Signature t = Signature::from_bytes(blob);
  EXPECT_EQ(t.channels(), 3);
  ASSERT_TRUE(s.compatible(t));
  for (size_t i = 0; i < s.padded_size(); ++i) ASSERT_EQ(s.data()[i], t.data()[i]);
  EXPECT_FLOAT_EQ(signature_similarity(s, t), 1.0f);
  const HistogramPyramid back = t.dequantize();
  EXPECT_EQ(back.channels, 3);
  EXPECT_GT(pyramid_similarity(back, p), 0.99f);  // quantization of ~1e-5 masses at 1.9e-6
  const size_t n0 = histogram_level_size(HistogramLayout::kSymmetricCube, 32);
  const double shares[3] = {0.5, 0.3, 0.2};
  for (int c = 0; c < 3; ++c)  // the channels keep their shares
    EXPECT_NEAR(std::accumulate(back.levels[0].begin() + static_cast<std::ptrdiff_t>(c * n0),
                                back.levels[0].begin() + static_cast<std::ptrdiff_t>((c + 1) * n0), 0.0),
                shares[c], 2e-3);
  // A single-channel signature is not comparable with it.
  const Signature single = Signature::quantize(random_cube_pyramid(32, rng));
  EXPECT_FALSE(single.compatible(s));
  EXPECT_THROW(signature_similarity(single, s), InputError);
  // Version-1 blobs (no channel byte) still parse, as one channel.
  std::vector<std::uint8_t> v2 = single.to_bytes();
  ASSERT_EQ(v2[3], 2);
  ASSERT_EQ(v2[6], 1);  // channel byte
  std::vector<std::uint8_t> v1(v2.begin(), v2.begin() + 6);
  v1[3] = 1;
  v1.insert(v1.end(), v2.begin() + 7, v2.end() - 4);
  const std::uint32_t h = test_fnv1a(v1);
  for (int k = 0; k < 4; ++k) v1.push_back(static_cast<std::uint8_t>((h >> (8 * k)) & 0xFF));
  const Signature old = Signature::from_bytes(v1);
  EXPECT_EQ(old.channels(), 1);
  ASSERT_TRUE(old.compatible(single));
  EXPECT_FLOAT_EQ(signature_similarity(old, single), 1.0f);
  // Version 3 and a zero channel count are refused.
  std::vector<std::uint8_t> bad = v2;
  bad[6] = 0;
  bad.resize(bad.size() - 4);
  std::uint32_t hb = test_fnv1a(bad);
  for (int k = 0; k < 4; ++k) bad.push_back(static_cast<std::uint8_t>((hb >> (8 * k)) & 0xFF));
  EXPECT_THROW(Signature::from_bytes(bad), InputError);
  bad = v2;
  bad[3] = 3;
  bad.resize(bad.size() - 4);
  hb = test_fnv1a(bad);
  for (int k = 0; k < 4; ++k) bad.push_back(static_cast<std::uint8_t>((hb >> (8 * k)) & 0xFF));
  EXPECT_THROW(Signature::from_bytes(bad), InputError);
}

TEST(SignatureIndex, MultiChannelScanExactly) {
  std::mt19937 rng(23);
  std::vector<Signature> lib;
  for (int i = 0; i < 12; ++i)
    lib.push_back(Signature::quantize(
        make_pyramid(HistogramLayout::kSymmetricCube, 32, random_channels(32, {1.0 / 3, 1.0 / 3, 1.0 / 3}, rng, nullptr), 3)));
  SignatureIndex index;
  for (const Signature& s : lib) index.add(s);
  EXPECT_THROW(index.add(Signature::quantize(random_cube_pyramid(32, rng))), InputError);  // 1 channel
  index.commit();
  for (size_t qi = 0; qi < lib.size(); qi += 3) {
    const std::vector<float> s = index.scan(lib[qi]);
    for (size_t i = 0; i < lib.size(); ++i) EXPECT_FLOAT_EQ(s[i], signature_similarity(lib[qi], lib[i])) << qi << " " << i;
    EXPECT_NEAR(s[qi], 1.0f, 1e-6);
  }
}

}  // namespace
}  // namespace inspire
