#include "descriptors/d2.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numeric>
#include <random>

#include "core/error.h"
#include "sampling/sample_surface.h"
#include "test_util.h"

namespace inspire {
namespace {

const Vec3 kCentre(0.5f, 0.5f, 0.5f);
const Vec3 kExt(0.5f, 0.3f, 0.2f);

SampleSet sample(const Mesh& m, std::uint64_t seed, int count = 3000) {
  SampleSurfaceOptions o;
  o.count = count;
  o.seed = seed;
  return sample_surface(m, o);
}

Mesh box() { return test::make_box(kCentre - 0.5f * kExt, kCentre + 0.5f * kExt); }

Mesh rotated(Mesh m) {
  const Eigen::Matrix3f R = Eigen::AngleAxisf(1.1f, Vec3(3, -1, 2).normalized()).toRotationMatrix();
  for (int i = 0; i < m.num_vertices(); ++i) m.V.row(i) = (R * (m.V.row(i).transpose() - kCentre) + kCentre).transpose();
  return m;
}

TEST(D2, ShapeOfTheResult) {
  const SampleSet s = sample(box(), 1, 800);
  const D2Result r = compute_d2(s);
  EXPECT_EQ(r.pairs, 800LL * 799 / 2);
  ASSERT_EQ(r.pyramid.layout, HistogramLayout::kLine);
  ASSERT_EQ(r.pyramid.base_bins, 64);
  ASSERT_EQ(r.pyramid.num_levels(), 7);
  for (const auto& lv : r.pyramid.levels) {
    EXPECT_NEAR(std::accumulate(lv.begin(), lv.end(), 0.0), 1.0, 1e-5);
    for (float v : lv) EXPECT_GE(v, 0.0f);
  }
  // The box's diagonal is 0.62 of the unit cube's: no mass far beyond it.
  const auto& h = r.pyramid.levels[0];
  const int last = static_cast<int>(std::ceil(kExt.norm() / std::sqrt(3.0f) * 64)) + 2;
  double beyond = 0;
  for (int b = last; b < 64; ++b) beyond += h[static_cast<size_t>(b)];
  EXPECT_LT(beyond, 1e-6);
  EXPECT_FLOAT_EQ(signature_similarity(d2_signature(s), d2_signature(s)), 1.0f);
}

TEST(D2, MatchesBruteForceSplatting) {
  const SampleSet s = sample(box(), 2, 300);
  const double sigma = gaussian_sigma_for_own_bin_mass(0.5);
  std::vector<double> h(64, 0.0);
  double w[5];
  for (int i = 0; i < s.size(); ++i)
    for (int j = i + 1; j < s.size(); ++j) {
      const int f = gaussian_splat((s.P.row(i) - s.P.row(j)).norm() / std::sqrt(3.0) * 64, sigma, 2, 64, w);
      for (int t = 0; t < 5; ++t)
        if (w[t] > 0) h[static_cast<size_t>(f + t)] += w[t];
    }
  const HistogramPyramid ref = make_pyramid(HistogramLayout::kLine, 64, std::vector<float>(h.begin(), h.end()));
  const HistogramPyramid d2 = compute_d2(s).pyramid;
  double l1 = 0;
  for (size_t b = 0; b < 64; ++b) l1 += std::abs(ref.levels[0][b] - d2.levels[0][b]);
  EXPECT_LT(l1, 0.005);
  EXPECT_GT(pyramid_similarity(ref, d2), 0.998f);
}

TEST(D2, RotationInvariantAndDiscriminative) {
  const Signature a = d2_signature(sample(box(), 1));
  const Signature b = d2_signature(sample(rotated(box()), 2));
  const Signature sphere = d2_signature(sample(test::make_sphere(kCentre, 0.45f, 3), 3));
  const Vec3 rod_ext(0.9f, 0.05f, 0.05f);
  const Signature rod = d2_signature(sample(test::make_box(kCentre - 0.5f * rod_ext, kCentre + 0.5f * rod_ext), 4));
  const float rot = signature_similarity(a, b);
  EXPECT_GT(rot, 0.95f);
  EXPECT_LT(signature_similarity(a, sphere), rot - 0.15f);
  EXPECT_LT(signature_similarity(a, rod), rot - 0.15f);
  EXPECT_FLOAT_EQ(signature_similarity(a, rod), signature_similarity(rod, a));
  // Scanning gives the same numbers.
  SignatureIndex index;
  index.add(a);
  index.add(sphere);
  index.add(rod);
  index.commit();
  const std::vector<float> s = index.scan(b);
  EXPECT_NEAR(s[0], rot, 1e-6);
  EXPECT_NEAR(s[1], signature_similarity(b, sphere), 1e-6);
  EXPECT_NEAR(s[2], signature_similarity(b, rod), 1e-6);
}

TEST(D2, SubsamplingAndDeterminism) {
  const SampleSet s = sample(box(), 5, 3000);
  const Signature full = d2_signature(s);
  D2Options o;
  o.max_pairs = 200000;
  const D2Result r = compute_d2(s, o);
  EXPECT_NEAR(static_cast<double>(r.pairs), 200000.0, 5000.0);
  EXPECT_GT(signature_similarity(full, Signature::quantize(r.pyramid)), 0.97f);
  o.parallel = false;
  EXPECT_EQ(d2_signature(s, o).to_bytes(), Signature::quantize(r.pyramid).to_bytes());
  D2Options serial;
  serial.parallel = false;
  EXPECT_EQ(d2_signature(s, serial).to_bytes(), full.to_bytes());
}

TEST(D2, BadInputThrows) {
  SampleSet s = sample(box(), 6, 50);
  SampleSet one = s;
  one.P.conservativeResize(1, 3);
  EXPECT_THROW(compute_d2(one), InputError);
  EXPECT_THROW(compute_d2(SampleSet{}), InputError);
  SampleSet nan = s;
  nan.P(3, 2) = NAN;
  EXPECT_THROW(compute_d2(nan), InputError);
  D2Options o;
  o.bins = 48;
  EXPECT_THROW(compute_d2(s, o), InputError);
  o = {};
  o.distance_subbins = 0;
  EXPECT_THROW(compute_d2(s, o), InputError);
  o = {};
  o.own_bin_mass = 0;
  EXPECT_THROW(compute_d2(s, o), InputError);
}

}  // namespace
}  // namespace inspire
