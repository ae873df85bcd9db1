#include "descriptors/local_signature.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "core/error.h"
#include "descriptors/shape_diameter.h"
#include "geometry/normalize.h"
#include "io/load_mesh.h"
#include "sampling/sample_surface.h"
#include "sdf_samples.h"
#include "test_util.h"

namespace inspire {
namespace {

// A box and a sphere side by side, in the unit cube, with the real SDF step.
Mesh two_parts() {
  return test::merge(test::make_box(Vec3(0.05f, 0.3f, 0.3f), Vec3(0.45f, 0.7f, 0.7f)),
                     test::make_sphere(Vec3(0.75f, 0.5f, 0.5f), 0.2f, 3));
}

SampleSet samples_of(const Mesh& m, int n, std::uint64_t seed = 1) { return test::sdf_samples(m, n, seed); }

// Flips the stored normal of a random third of the samples (a polygon soup's flipped faces).
SampleSet flip_some(SampleSet s, std::uint64_t seed, std::vector<bool>* flipped = nullptr) {
  std::mt19937_64 rng(seed);
  if (flipped) flipped->assign(static_cast<size_t>(s.size()), false);
  for (int i = 0; i < s.size(); ++i)
    if (rng() % 3 == 0) {
      s.N.row(i) = -s.N.row(i);
      if (flipped) (*flipped)[static_cast<size_t>(i)] = true;
    }
  return s;
}

LocalSignatureOptions one_thread() {
  LocalSignatureOptions o;
  o.threads = 1;
  return o;
}

// Every pyramid level of both parts sums to kQuant.
void expect_levels_normalized(const LocalSignatures& s, int i) {
  const auto& L = s.layout();
  auto check = [&](const std::uint16_t* p, int rows, int cols, const char* what) {
    while (rows * cols > 1) {
      long sum = 0;
      for (int k = 0; k < rows * cols; ++k) sum += p[k];
      EXPECT_EQ(sum, LocalSignatures::kQuant) << what << " level " << rows << "x" << cols << " of sample " << i;
      p += rows * cols;
      rows = std::max(1, rows / 2);
      cols = std::max(1, cols / 2);
    }
  };
  check(s.row(i), L.spin_bins, L.spin_bins, "spin");
  check(s.row(i) + s.spin_padded(), L.sdf_bins, L.dist_bins, "sdf-distance");
}

TEST(LocalSignature, LayoutAndMass) {
  const SampleSet s = samples_of(two_parts(), 600);
  const LocalSignatureResult r = compute_local_signatures(s, one_thread());
  ASSERT_EQ(r.signatures.size(), 600);
  ASSERT_EQ(r.normal_sign.size(), 600u);
  EXPECT_EQ(r.signatures.stride() % 32, 0u);
  EXPECT_EQ(r.signatures.spin_padded() % 32, 0u);
  EXPECT_GE(r.signatures.spin_padded(), 32u * 32u);
  for (int i = 0; i < r.signatures.size(); i += 37) {
    expect_levels_normalized(r.signatures, i);
    const std::vector<float> spin = r.signatures.spin_image(i);
    const std::vector<float> hist = r.signatures.sdf_distance_histogram(i);
    ASSERT_EQ(spin.size(), 1024u);
    ASSERT_EQ(hist.size(), 256u);
    EXPECT_NEAR(std::accumulate(spin.begin(), spin.end(), 0.0), 1.0, 1e-4);
    EXPECT_NEAR(std::accumulate(hist.begin(), hist.end(), 0.0), 1.0, 1e-4);
    for (float v : spin) EXPECT_GE(v, 0.0f);
  }
}

TEST(LocalSignature, SimilarityIsOneForItselfSymmetricAndInRange) {
  const SampleSet s = samples_of(two_parts(), 400);
  const LocalSignatures a = compute_local_signatures(s, one_thread()).signatures;
  for (int i = 0; i < a.size(); i += 13) {
    const SignaturePairSimilarity self = signature_similarity(a, i, a, i);
    EXPECT_FLOAT_EQ(self.spin, 1.0f);
    EXPECT_FLOAT_EQ(self.hist, 1.0f);
    for (int j = 0; j < a.size(); j += 29) {
      const SignaturePairSimilarity ij = signature_similarity(a, i, a, j), ji = signature_similarity(a, j, a, i);
      EXPECT_EQ(ij.spin, ji.spin);
      EXPECT_EQ(ij.hist, ji.hist);
      EXPECT_GT(ij.spin, 0.0f);
      EXPECT_LE(ij.spin, 1.0f);
      EXPECT_GE(ij.hist, 0.0f);
      EXPECT_LE(ij.hist, 1.0f);
      EXPECT_FLOAT_EQ(correspondence(a, i, a, j), ij.spin * ij.hist);
    }
  }
}

TEST(LocalSignature, SimdSimilarityMatchesTheFloatReference) {
  const SampleSet s = samples_of(two_parts(), 300);
  const LocalSignatures a = compute_local_signatures(s, one_thread()).signatures;
  for (int i = 0; i < a.size(); i += 31)
    for (int j = 1; j < a.size(); j += 41) {
      const SignaturePairSimilarity q = signature_similarity(a, i, a, j);
      const std::vector<float> si = a.spin_image(i), sj = a.spin_image(j);
      const std::vector<float> hi = a.sdf_distance_histogram(i), hj = a.sdf_distance_histogram(j);
      EXPECT_NEAR(q.spin, pyramid_match_2d(si.data(), sj.data(), 32, 32), 1e-5);
      EXPECT_NEAR(q.hist, pyramid_match_2d(hi.data(), hj.data(), 16, 16), 1e-5);
    }
}

TEST(LocalSignature, PyramidMatchReference) {
  std::vector<float> a(16 * 16, 0.0f), b(16 * 16, 0.0f);
  a[0] = 1;
  b[16 * 16 - 1] = 1;
  EXPECT_FLOAT_EQ(pyramid_match_2d(a.data(), a.data(), 16, 16), 1.0f);
  // Opposite corners meet only at the 1 x 1 level: weight 1/16 of 1 + 1/2 + ... + 1/16.
  EXPECT_NEAR(pyramid_match_2d(a.data(), b.data(), 16, 16), (1.0 / 16) / (2.0 - 1.0 / 16), 1e-6);
  // Neighbouring bins meet from the first coarser level on: strictly more than corners.
  std::vector<float> c(16 * 16, 0.0f);
  c[1] = 1;
  const float near = pyramid_match_2d(a.data(), c.data(), 16, 16);
  EXPECT_GT(near, 0.4f);
  EXPECT_LT(near, 1.0f);
  // Unnormalized masses: the intersection divides by the larger mass.
  std::vector<float> d = a;
  d[0] = 3;
  EXPECT_NEAR(pyramid_match_2d(a.data(), d.data(), 16, 16), 1.0 / 3, 1e-6);
  EXPECT_THROW(pyramid_match_2d(a.data(), b.data(), 16, 12), InputError);
  std::vector<float> z(16 * 16, 0.0f);
  EXPECT_THROW(pyramid_match_2d(a.data(), z.data(), 16, 16), InputError);
}

TEST(LocalSignature, InvariantToRigidMotion) {
  const SampleSet s = samples_of(two_parts(), 500);
  SampleSet t = s;
  const Eigen::Matrix3f R = Eigen::AngleAxisf(0.7f, Vec3(1, 2, -1).normalized()).toRotationMatrix();
  const Vec3 c(0.5f, 0.5f, 0.5f), shift(0.02f, -0.03f, 0.01f);
  for (int i = 0; i < t.size(); ++i) {
    t.P.row(i) = (R * (s.P.row(i).transpose() - c) + c + shift).transpose();
    t.N.row(i) = (R * s.N.row(i).transpose()).transpose();
  }
  const LocalSignatures a = compute_local_signatures(s, one_thread()).signatures;
  const LocalSignatures b = compute_local_signatures(t, one_thread()).signatures;
  double mean = 0;
  for (int i = 0; i < a.size(); ++i) mean += correspondence(a, i, b, i);
  EXPECT_GT(mean / a.size(), 0.97);
}

TEST(LocalSignature, AutoOrientationIgnoresFlippedFaces) {
  const SampleSet s = samples_of(two_parts(), 800);
  std::vector<bool> flipped;
  const SampleSet f = flip_some(s, 7, &flipped);
  const LocalSignatureResult a = compute_local_signatures(s, one_thread());
  const LocalSignatureResult b = compute_local_signatures(f, one_thread());
  // The same geometric normal after the chosen signs: b's sign is a's, negated where flipped.
  int agree = 0, outward = 0;
  const Vec3 box_c(0.25f, 0.5f, 0.5f), ball_c(0.75f, 0.5f, 0.5f);
  for (int i = 0; i < s.size(); ++i) {
    const int sa = a.normal_sign[static_cast<size_t>(i)], sb = b.normal_sign[static_cast<size_t>(i)];
    agree += (sa == (flipped[static_cast<size_t>(i)] ? -sb : sb));
    const Vec3 p = s.P.row(i).transpose(), n = sa * Vec3(s.N.row(i).transpose());
    const Vec3 centre = (p - ball_c).norm() < 0.25f ? ball_c : box_c;
    outward += n.dot(p - centre) > 0;
  }
  EXPECT_GE(agree, 0.97 * s.size());
  EXPECT_GE(outward, 0.95 * s.size());  // both test meshes are closed: outward is known
  double mean = 0;
  for (int i = 0; i < s.size(); ++i) mean += correspondence(a.signatures, i, b.signatures, i);
  EXPECT_GT(mean / s.size(), 0.97);
}

TEST(LocalSignature, AsGivenTrustsTheNormalsAndFlippingMirrorsTheSpinImage) {
  const SampleSet s = samples_of(two_parts(), 300);
  SampleSet f = s;
  f.N.row(5) = -f.N.row(5);
  LocalSignatureOptions o = one_thread();
  o.orientation = NormalOrientation::kAsGiven;
  const LocalSignatureResult a = compute_local_signatures(s, o);
  const LocalSignatureResult b = compute_local_signatures(f, o);
  for (auto v : a.normal_sign) EXPECT_EQ(v, 1);
  EXPECT_LT(correspondence(a.signatures, 5, b.signatures, 5), 0.95f);  // the sign matters
  LocalSignatures c = b.signatures;
  c.flip_spin(5);
  EXPECT_GT(correspondence(a.signatures, 5, c, 5), 0.9995f);  // up to count rounding
  EXPECT_FLOAT_EQ(correspondence(a.signatures, 6, b.signatures, 6), 1.0f);  // untouched samples
}

TEST(LocalSignature, OrientNormalsOnAClosedSoup) {
  const Mesh m = test::make_sphere(Vec3(0.5f, 0.5f, 0.5f), 0.4f, 3);
  SampleSurfaceOptions so;
  so.count = 1500;
  const SampleSet f = flip_some(sample_surface(m, so), 3);
  const std::vector<std::int8_t> sign = orient_normals(f, 1);
  ASSERT_EQ(sign.size(), 1500u);
  int outward = 0;
  for (int i = 0; i < f.size(); ++i)
    outward += (sign[static_cast<size_t>(i)] * Vec3(f.N.row(i).transpose())).dot(Vec3(f.P.row(i).transpose()) - Vec3(0.5f, 0.5f, 0.5f)) > 0;
  EXPECT_GE(outward, 0.98 * f.size());
}

TEST(LocalSignature, SeparatesDifferentShapes) {
  // Samples of the sphere match other sphere samples better than box samples, and vice versa.
  const SampleSet s = samples_of(two_parts(), 800);
  const LocalSignatures a = compute_local_signatures(s, one_thread()).signatures;
  auto on_ball = [&](int i) { return (Vec3(s.P.row(i).transpose()) - Vec3(0.75f, 0.5f, 0.5f)).norm() < 0.25f; };
  int right = 0, total = 0;
  for (int i = 0; i < a.size(); i += 7) {
    int best = -1;
    float bv = -1;
    for (int j = 0; j < a.size(); ++j) {
      if (std::abs(i - j) == 0) continue;
      const float v = correspondence(a, i, a, j);
      if (v > bv) {
        bv = v;
        best = j;
      }
    }
    right += on_ball(best) == on_ball(i);
    ++total;
  }
  EXPECT_GE(right, 0.9 * total);
}

TEST(LocalSignature, SmallAndEmptyInputs) {
  SampleSet empty;
  const LocalSignatureResult e = compute_local_signatures(empty, one_thread());
  EXPECT_EQ(e.signatures.size(), 0);
  EXPECT_TRUE(e.signatures.empty());
  SampleSet one;
  one.P = MatX3f::Constant(1, 3, 0.5f);
  one.N = MatX3f(1, 3);
  one.N << 0, 0, 1;
  one.face = {0};
  one.sdf = {0.2f};
  const LocalSignatureResult r = compute_local_signatures(one, one_thread());
  ASSERT_EQ(r.signatures.size(), 1);
  expect_levels_normalized(r.signatures, 0);
  EXPECT_FLOAT_EQ(correspondence(r.signatures, 0, r.signatures, 0), 1.0f);
  // A zero normal (degenerate face) still gives a signature.
  one.N.setZero();
  EXPECT_EQ(compute_local_signatures(one, one_thread()).signatures.size(), 1);
}

TEST(LocalSignature, BadInputThrows) {
  SampleSet s = samples_of(two_parts(), 50);
  SampleSet no_sdf = s;
  no_sdf.sdf.clear();
  EXPECT_THROW(compute_local_signatures(no_sdf), InputError);
  SampleSet nan = s;
  nan.P(3, 1) = std::nanf("");
  EXPECT_THROW(compute_local_signatures(nan), InputError);
  SampleSet bad_sdf = s;
  bad_sdf.sdf[2] = std::numeric_limits<float>::infinity();
  EXPECT_THROW(compute_local_signatures(bad_sdf), InputError);
  SampleSet short_n = s;
  short_n.N.conservativeResize(10, 3);
  EXPECT_THROW(compute_local_signatures(short_n), InputError);
  LocalSignatureOptions o;
  o.spin_bins = 24;
  EXPECT_THROW(compute_local_signatures(s, o), InputError);
  o = {};
  o.radius = 0;
  EXPECT_THROW(compute_local_signatures(s, o), InputError);
  o = {};
  o.attenuation = 1.5f;
  EXPECT_THROW(compute_local_signatures(s, o), InputError);
  o = {};
  o.sdf_max = -1;
  EXPECT_THROW(compute_local_signatures(s, o), InputError);
  LocalSignatures sig = compute_local_signatures(s).signatures;
  std::vector<float> spin(1024, 0.0f), hist(256, 0.0f);
  EXPECT_THROW(sig.set(0, spin.data(), hist.data()), InputError);  // zero mass
  spin[3] = -1;
  hist[0] = 1;
  EXPECT_THROW(sig.set(0, spin.data(), hist.data()), InputError);  // negative bin
  spin[3] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(sig.set(0, spin.data(), hist.data()), InputError);  // NaN bin
  spin[3] = std::numeric_limits<float>::infinity();
  EXPECT_THROW(sig.set(0, spin.data(), hist.data()), InputError);  // infinite bin
  spin[3] = -std::numeric_limits<float>::denorm_min();
  EXPECT_THROW(sig.set(0, spin.data(), hist.data()), InputError);  // the smallest negative bin
  spin[3] = 1;
  hist[5] = -0.0f;  // negative zero is an empty bin
  EXPECT_THROW(sig.set(50, spin.data(), hist.data()), InputError);  // out of range
  EXPECT_NO_THROW(sig.set(0, spin.data(), hist.data()));
  EXPECT_EQ(sig.sdf_distance_histogram(0)[5], 0.0f);
  std::fill(hist.begin(), hist.end(), -0.0f);
  EXPECT_THROW(sig.set(0, spin.data(), hist.data()), InputError);  // zero mass, all of it negative zeros
}

TEST(LocalSignature, BlobRoundTripIsCompactAndClose) {
  const SampleSet s = samples_of(two_parts(), 3000);
  const LocalSignatures a = compute_local_signatures(s).signatures;
  const std::vector<std::uint8_t> blob = a.to_bytes();
  EXPECT_LE(blob.size(), 2u * 1024 * 1024);  // the storage target at default settings
  const LocalSignatures b = LocalSignatures::from_bytes(blob);
  ASSERT_EQ(b.size(), a.size());
  EXPECT_TRUE(b.compatible(a));
  EXPECT_EQ(b.stride(), a.stride());
  double mean = 0, worst = 1;
  for (int i = 0; i < a.size(); ++i) {
    expect_levels_normalized(b, i);
    const float c = correspondence(a, i, b, i);
    mean += c;
    worst = std::min<double>(worst, c);
  }
  EXPECT_GT(mean / a.size(), 0.99);
  EXPECT_GT(worst, 0.95);
  // Similarities between samples survive the 8-bit storage.
  double err = 0;
  int n = 0;
  for (int i = 0; i < a.size(); i += 97)
    for (int j = 3; j < a.size(); j += 101, ++n) err += std::abs(correspondence(a, i, a, j) - correspondence(b, i, b, j));
  EXPECT_LT(err / n, 0.01);
  // Deterministic: the same signatures give the same bytes.
  EXPECT_EQ(a.to_bytes(), blob);
}

TEST(LocalSignature, MalformedBlobsThrowInputError) {
  const SampleSet s = samples_of(two_parts(), 40);
  const std::vector<std::uint8_t> good = compute_local_signatures(s).signatures.to_bytes();
  ASSERT_NO_THROW(LocalSignatures::from_bytes(good));
  EXPECT_THROW(LocalSignatures::from_bytes(nullptr, 0), InputError);
  EXPECT_THROW(LocalSignatures::from_bytes(std::vector<std::uint8_t>{}), InputError);
  std::vector<std::uint8_t> magic = good;
  magic[0] = 'X';
  EXPECT_THROW(LocalSignatures::from_bytes(magic), InputError);
  std::vector<std::uint8_t> corrupt = good;
  corrupt[good.size() / 2] ^= 0x5a;
  EXPECT_THROW(LocalSignatures::from_bytes(corrupt), InputError);
  std::vector<std::uint8_t> trailing = good;
  trailing.push_back(0);
  EXPECT_THROW(LocalSignatures::from_bytes(trailing), InputError);
  // Every truncation and many random byte flips: InputError, never a crash.
  for (size_t n = 0; n < good.size(); n += std::max<size_t>(1, good.size() / 200))
    EXPECT_THROW(LocalSignatures::from_bytes(good.data(), n), InputError) << "truncated to " << n;
  std::mt19937_64 rng(5);
  for (int t = 0; t < 200; ++t) {
    std::vector<std::uint8_t> b = good;
    b[rng() % b.size()] ^= static_cast<std::uint8_t>(1 + rng() % 255);
    EXPECT_THROW(LocalSignatures::from_bytes(b), InputError);
  }
}

TEST(LocalSignature, ParallelEqualsSerial) {
  const SampleSet s = samples_of(two_parts(), 700);
  LocalSignatureOptions par;
  par.threads = 2;
  const LocalSignatureResult a = compute_local_signatures(s, one_thread());
  const LocalSignatureResult b = compute_local_signatures(s, par);
  EXPECT_EQ(a.normal_sign, b.normal_sign);
  for (int i = 0; i < a.signatures.size(); ++i)
    ASSERT_TRUE(std::equal(a.signatures.row(i), a.signatures.row(i) + a.signatures.stride(), b.signatures.row(i)));
}

// Signatures of a few listed samples are those samples' rows of the whole set's, as given and
// oriented (from a soup with flipped faces), in the listed order; a source out of range throws.
TEST(LocalSignature, SignaturesOfListedSamplesAreTheirRowsOfTheWholeSet) {
  const SampleSet s = flip_some(samples_of(two_parts(), 500), 3);
  const std::vector<int> sources = {499, 0, 17, 17, 250};
  for (const NormalOrientation orientation : {NormalOrientation::kAsGiven, NormalOrientation::kAuto}) {
    LocalSignatureOptions o;
    o.threads = orientation == NormalOrientation::kAuto ? 2 : 1;
    o.orientation = orientation;
    const LocalSignatureResult all = compute_local_signatures(s, o);
    const LocalSignatureResult some = compute_local_signatures_of(s, sources, o);
    ASSERT_EQ(some.signatures.size(), static_cast<int>(sources.size()));
    ASSERT_EQ(some.normal_sign.size(), sources.size());
    int flipped = 0;
    for (std::size_t r = 0; r < sources.size(); ++r) {
      const int i = sources[r];
      EXPECT_EQ(some.normal_sign[r], all.normal_sign[static_cast<std::size_t>(i)]);
      flipped += some.normal_sign[r] < 0;
      // Equal up to the count rounding of a mirrored in-plane sample (the mirror of
      // compute_local_signatures' flip against the image made with the flipped normal).
      EXPECT_GT(correspondence(some.signatures, static_cast<int>(r), all.signatures, i), 0.9995f) << "source " << r;
    }
    if (orientation == NormalOrientation::kAuto) {
      EXPECT_GT(flipped, 0);  // the flipped faces were found
    } else {
      for (std::size_t r = 0; r < sources.size(); ++r)  // the very rows
        EXPECT_TRUE(std::equal(some.signatures.row(static_cast<int>(r)), some.signatures.row(static_cast<int>(r)) + some.signatures.stride(),
                               all.signatures.row(sources[r])));
    }
  }
  EXPECT_EQ(compute_local_signatures_of(s, {}).signatures.size(), 0);
  EXPECT_THROW(compute_local_signatures_of(s, {0, 500}), InputError);
  EXPECT_THROW(compute_local_signatures_of(s, {-1}), InputError);
}

// A plain float reference of the pair pass (kAsGiven normals): each other sample counted at the
// centre of its half-resolution cell (two half counts on each side of the centre line when it
// lies in the tangent plane), folded with tent weights (1/4, 3/4, 3/4, 1/4) per axis, mass past
// an edge kept in the edge bin; the histograms then quantized by LocalSignatures::set.
void reference_histograms(const SampleSet& s, int i, const LocalSignatureOptions& o, std::vector<float>& spin,
                          std::vector<float>& hist) {
  const int sb = o.spin_bins, fs = 2 * sb, hr = 2 * o.sdf_bins, hc = 2 * o.dist_bins;
  std::vector<float> sf(static_cast<size_t>(fs * fs), 0.0f), hf(static_cast<size_t>(hr * hc), 0.0f);
  const Vec3 p = s.P.row(i).transpose();
  const Vec3 n = s.N.row(i).transpose().normalized();
  for (int j = 0; j < s.size(); ++j) {
    const Vec3 d = s.P.row(j).transpose() - p;
    const float b = n.dot(d), r2 = d.squaredNorm();
    const float alpha = std::sqrt(std::max(r2 - b * b, 0.0f));
    const int c = std::min(static_cast<int>(alpha * static_cast<float>(fs) / o.spin_extent), fs - 1);
    const int q = std::min(static_cast<int>(std::abs(b) * static_cast<float>(fs) / (2 * o.spin_extent)), sb - 1);
    const int r = b >= 0 ? sb + q : sb - 1 - q;
    if (std::abs(b) < 1e-5f) {
      sf[static_cast<size_t>((sb - 1) * fs + c)] += 0.5f;
      sf[static_cast<size_t>(sb * fs + c)] += 0.5f;
    } else {
      sf[static_cast<size_t>(r * fs + c)] += 1.0f;
    }
    if (r2 < o.radius * o.radius) {
      const int dc = std::min(static_cast<int>(std::sqrt(r2) * static_cast<float>(hc) / o.radius), hc - 1);
      const int sr = std::min(static_cast<int>(std::max(s.sdf[static_cast<size_t>(j)], 0.0f) * static_cast<float>(hr) / o.sdf_max), hr - 1);
      hf[static_cast<size_t>(sr * hc + dc)] += 1.0f;
    }
  }
  auto fold = [](const std::vector<float>& f, int rows, int cols) {
    std::vector<float> out(static_cast<size_t>(rows * cols), 0.0f);
    for (int a = 0; a < 2 * rows; ++a)
      for (int m = 0; m < 2 * cols; ++m) {
        const float v = f[static_cast<size_t>(a * 2 * cols + m)];
        const int ra = a / 2, rb = std::clamp(a % 2 == 0 ? ra - 1 : ra + 1, 0, rows - 1);
        const int ca = m / 2, cb = std::clamp(m % 2 == 0 ? ca - 1 : ca + 1, 0, cols - 1);
        out[static_cast<size_t>(ra * cols + ca)] += 0.5625f * v;
        out[static_cast<size_t>(ra * cols + cb)] += 0.1875f * v;
        out[static_cast<size_t>(rb * cols + ca)] += 0.1875f * v;
        out[static_cast<size_t>(rb * cols + cb)] += 0.0625f * v;
      }
    return out;
  };
  spin = fold(sf, sb, sb);
  hist = fold(hf, o.sdf_bins, o.dist_bins);
}

TEST(LocalSignature, MatchesAPlainReference) {
  // 700 samples: a full chunk of the pair pass, a partial one and a partial vector at the end;
  // the box's faces give in-plane neighbours. The reference bins in plain float (the pass's FMA
  // may put a sample on a bin boundary into the other bin): per sample at most two samples'
  // worth of mass may move.
  const SampleSet s = samples_of(two_parts(), 700);
  LocalSignatureOptions o = one_thread();
  o.orientation = NormalOrientation::kAsGiven;
  const LocalSignatures got = compute_local_signatures(s, o).signatures;
  LocalSignatures ref(got.layout(), s.size());
  std::vector<float> spin, hist;
  int identical = 0, checked = 0;
  for (int i = 0; i < s.size(); i += 7) {
    reference_histograms(s, i, o, spin, hist);
    ref.set(i, spin.data(), hist.data());
    long l1 = 0;
    for (std::size_t k = 0; k < got.stride(); ++k) l1 += std::abs(static_cast<int>(got.row(i)[k]) - static_cast<int>(ref.row(i)[k]));
    EXPECT_LE(l1, 2L * 2 * LocalSignatures::kQuant * 2 * 6 / s.size()) << "sample " << i;  // 6 levels, 2 parts
    identical += l1 == 0;
    ++checked;
  }
  EXPECT_GE(identical, checked * 9 / 10);
}

TEST(LocalSignature, LargeSetsKeepTheirRows) {
  // 3000 samples take more than 4 MB: the rows come from the huge-page path of the allocator.
  LocalSignatures::Layout L;
  L.spin_bins = 32;
  L.sdf_bins = L.dist_bins = 16;
  L.spin_extent = 1.7f;
  L.radius = 0.15f;
  L.sdf_max = 0.5f;
  L.attenuation = 0.5f;
  LocalSignatures a(L, 3000);
  ASSERT_GE(a.memory_bytes(), std::size_t{4} << 20);
  std::vector<float> spin(1024), hist(256);
  EXPECT_EQ(a.row(a.size() - 1)[0], 0);  // rows start at zero
  for (int i = 0; i < a.size(); ++i) {
    for (int k = 0; k < 1024; ++k) spin[static_cast<size_t>(k)] = static_cast<float>((k * 7 + i) % 13);
    for (int k = 0; k < 256; ++k) hist[static_cast<size_t>(k)] = static_cast<float>((k + i) % 5);
    a.set(i, spin.data(), hist.data());
  }
  const LocalSignatures b = a;  // copy
  LocalSignatures c = LocalSignatures::from_bytes(a.to_bytes());
  LocalSignatures d = std::move(c);
  ASSERT_EQ(d.size(), a.size());
  for (int i = 0; i < a.size(); i += 299) {
    EXPECT_TRUE(std::equal(a.row(i), a.row(i) + a.stride(), b.row(i)));
    EXPECT_EQ(d.row(i)[a.stride() - 1], 0);  // padding
    expect_levels_normalized(d, i);
    EXPECT_GT(correspondence(a, i, d, i), 0.95f);  // the stored form is close
  }
}

TEST(LocalSignature, RealModelOrientationAndStorage) {
  const auto dir = test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "LPSB data absent";
  Mesh mesh = load_mesh(*dir / "Airplane" / "61.off").mesh;
  normalize_to_unit_cube(mesh);
  SampleSet s = sample_surface(mesh);
  ShapeDiameterOptions sdo;
  const ShapeDiameterResult sd = compute_shape_diameter(mesh, s, sdo);
  const LocalSignatureResult r = compute_local_signatures(s);
  // The samples-only orientation agrees with the SDF step's ray-parity inside test.
  int agree = 0, decided = 0;
  for (int i = 0; i < s.size(); ++i) {
    if (sd.inward[static_cast<size_t>(i)] == 0) continue;
    ++decided;
    agree += r.normal_sign[static_cast<size_t>(i)] == (sd.inward[static_cast<size_t>(i)] < 0 ? 1 : -1);
  }
  ASSERT_GT(decided, s.size() / 2);
  EXPECT_GE(agree, 0.9 * decided);
  EXPECT_LE(r.signatures.to_bytes().size(), 2u * 1024 * 1024);
}

}  // namespace
}  // namespace inspire
