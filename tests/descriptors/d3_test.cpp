#include "descriptors/d3.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numeric>
#include <random>

#include "core/error.h"
#include "descriptors/shape_diameter.h"
#include "sampling/sample_surface.h"
#include "test_util.h"

namespace inspire {
namespace {

using test::make_box;
using test::make_sphere;

const Vec3 kCentre(0.5f, 0.5f, 0.5f);

Eigen::Matrix3f some_rotation() {
  return (Eigen::AngleAxisf(0.7f, Vec3(1, 2, 3).normalized()) * Eigen::AngleAxisf(1.9f, Vec3::UnitZ())).toRotationMatrix();
}

Mesh rotated(Mesh m, const Eigen::Matrix3f& R) {
  for (int i = 0; i < m.num_vertices(); ++i) m.V.row(i) = (R * (m.V.row(i).transpose() - kCentre) + kCentre).transpose();
  return m;
}

// Synthetic, rotation-invariant SDF of a box rotated by R with side lengths `ext`: the box's
// thickness along each sample's face normal, divided by the box diagonal.
void box_sdf(SampleSet& s, const Eigen::Matrix3f& R, const Vec3& ext) {
  s.sdf.resize(static_cast<size_t>(s.size()));
  for (int i = 0; i < s.size(); ++i) {
    const Vec3 n = R.transpose() * s.N.row(i).transpose();
    s.sdf[static_cast<size_t>(i)] = n.cwiseAbs().dot(ext) / ext.norm();
  }
}

SampleSet sample(const Mesh& m, std::uint64_t seed, int count = 3000) {
  SampleSurfaceOptions o;
  o.count = count;
  o.seed = seed;
  return sample_surface(m, o);
}

const Vec3 kExt(0.5f, 0.3f, 0.2f);
Mesh box() { return make_box(kCentre - 0.5f * kExt, kCentre + 0.5f * kExt); }

double level_sum(const std::vector<float>& v) { return std::accumulate(v.begin(), v.end(), 0.0); }

// Mass of channel c of level l (channels stored one after the other).
double channel_mass(const HistogramPyramid& p, int l, int c) {
  const int res = p.base_bins >> l;
  const size_t n = histogram_level_size(p.layout, res);
  const auto& v = p.levels[static_cast<size_t>(l)];
  return std::accumulate(v.begin() + static_cast<std::ptrdiff_t>(c * n), v.begin() + static_cast<std::ptrdiff_t>((c + 1) * n), 0.0);
}

TEST(D3, ShapeOfTheResult) {
  SampleSet s = sample(box(), 1, 500);
  box_sdf(s, Eigen::Matrix3f::Identity(), kExt);
  // The paper's D3: one channel, distances over the unit-cube diagonal.
  const D3Result r = compute_d3(s, d3_paper_options());
  EXPECT_EQ(r.pairs, 500LL * 499 / 2);
  EXPECT_FLOAT_EQ(r.max_distance, std::sqrt(3.0f));
  ASSERT_EQ(r.pyramid.layout, HistogramLayout::kSymmetricCube);
  ASSERT_EQ(r.pyramid.base_bins, 32);
  ASSERT_EQ(r.pyramid.channels, 1);
  ASSERT_EQ(r.pyramid.num_levels(), 6);
  for (int l = 0; l < 6; ++l) {
    const int res = 32 >> l;
    ASSERT_EQ(r.pyramid.levels[static_cast<size_t>(l)].size(), static_cast<size_t>(res * res * (res + 1) / 2));
    EXPECT_NEAR(level_sum(r.pyramid.levels[static_cast<size_t>(l)]), 1.0, 1e-4);
    for (float v : r.pyramid.levels[static_cast<size_t>(l)]) ASSERT_GE(v, 0.0f);
  }
  // The defaults: three 16^3 channels of equal weight, each holding a third of every level;
  // the own largest pair distance (below the box diagonal, above 95% of it).
  const D3Options o;
  ASSERT_EQ(o.channels.size(), 3u);
  const D3Result d = compute_d3(s);
  EXPECT_EQ(d.pairs, 500LL * 499 / 2);
  EXPECT_LE(d.max_distance, kExt.norm() + 1e-4f);
  EXPECT_GT(d.max_distance, 0.95f * kExt.norm());
  ASSERT_EQ(d.pyramid.base_bins, 16);
  ASSERT_EQ(d.pyramid.channels, 3);
  ASSERT_EQ(d.pyramid.num_levels(), 5);
  for (int l = 0; l < 5; ++l) {
    const int res = 16 >> l;
    ASSERT_EQ(d.pyramid.levels[static_cast<size_t>(l)].size(), static_cast<size_t>(3 * res * res * (res + 1) / 2));
    EXPECT_NEAR(level_sum(d.pyramid.levels[static_cast<size_t>(l)]), 1.0, 1e-4);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(channel_mass(d.pyramid, l, c), 1.0 / 3, 1e-4) << l << " " << c;
    for (float v : d.pyramid.levels[static_cast<size_t>(l)]) ASSERT_GE(v, 0.0f);
  }
}

// Reference: every pair splatted exactly (no counting grid), both orders, into a full cube.
std::vector<float> brute_force_level0(const SampleSet& s, int B, float maxd) {
  const double sigma = gaussian_sigma_for_own_bin_mass(0.5);
  std::vector<double> full(static_cast<size_t>(B * B * B), 0.0);
  double wa[5], wb[5], wd[5];
  for (int i = 0; i < s.size(); ++i)
    for (int j = i + 1; j < s.size(); ++j) {
      const double d = (s.P.row(i) - s.P.row(j)).norm() / maxd;
      const int fa = gaussian_splat(s.sdf[static_cast<size_t>(i)] * B, sigma, 2, B, wa);
      const int fb = gaussian_splat(s.sdf[static_cast<size_t>(j)] * B, sigma, 2, B, wb);
      const int fd = gaussian_splat(d * B, sigma, 2, B, wd);
      for (int x = 0; x < 5; ++x)
        for (int y = 0; y < 5; ++y)
          for (int z = 0; z < 5; ++z) {
            const double w = wa[x] * wb[y] * wd[z];
            if (w == 0) continue;
            full[static_cast<size_t>(((fa + x) * B + fb + y) * B + fd + z)] += w;  // (i, j)
            full[static_cast<size_t>(((fb + y) * B + fa + x) * B + fd + z)] += w;  // (j, i)
          }
    }
  std::vector<float> folded(histogram_level_size(HistogramLayout::kSymmetricCube, B), 0.0f);
  for (int a = 0; a < B; ++a)
    for (int b = 0; b < B; ++b)
      for (int d = 0; d < B; ++d)
        folded[static_cast<size_t>(symmetric_row_index(a, b, B) * B + d)] += static_cast<float>(full[static_cast<size_t>((a * B + b) * B + d)]);
  return folded;
}

TEST(D3, MatchesBruteForceSplatting) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0, 1);
  SampleSet s;
  s.P.resize(120, 3);
  s.sdf.resize(120);
  for (int i = 0; i < 120; ++i) {
    s.P.row(i) = Vec3(u(rng), u(rng), 0.6f * u(rng));
    s.sdf[static_cast<size_t>(i)] = 0.1f + 0.5f * u(rng) * u(rng);
  }
  const HistogramPyramid ref = make_pyramid(HistogramLayout::kSymmetricCube, 32, brute_force_level0(s, 32, std::sqrt(3.0f)));
  D3Options fine = d3_paper_options();
  fine.sdf_subbins = 16;
  fine.distance_subbins = 16;
  const HistogramPyramid a = compute_d3(s, fine).pyramid;
  const HistogramPyramid b = compute_d3(s, d3_paper_options()).pyramid;  // default 4 sub-bins
  double l1a = 0, l1b = 0;
  for (size_t k = 0; k < ref.levels[0].size(); ++k) {
    l1a += std::abs(a.levels[0][k] - ref.levels[0][k]);
    l1b += std::abs(b.levels[0][k] - ref.levels[0][k]);
  }
  std::printf("L1 to brute force: fine grid %.4f, default grid %.4f\n", l1a, l1b);
  EXPECT_LT(l1a, 0.015);  // counting grid at 1/16 bin
  EXPECT_LT(l1b, 0.06);   // default grid
  EXPECT_GT(pyramid_similarity(ref, a), 0.995f);
  EXPECT_GT(pyramid_similarity(ref, b), 0.98f);
  // Pure bleeding is what is computed: without it (sigma -> hard bins) the result is far.
  D3Options hard = fine;
  hard.sigma_bins = 1e-3f;
  const float hard_sim = pyramid_similarity(ref, compute_d3(s, hard).pyramid);
  std::printf("similarity to brute force: fine %.4f default %.4f hard bins %.4f\n", pyramid_similarity(ref, a), pyramid_similarity(ref, b), hard_sim);
  EXPECT_LT(hard_sim, 0.9f);
}

TEST(D3, RotationInvariantAndDiscriminative) {
  const Eigen::Matrix3f I = Eigen::Matrix3f::Identity(), R = some_rotation();
  SampleSet a = sample(box(), 1);
  box_sdf(a, I, kExt);
  SampleSet same_samples_rotated = sample(rotated(box(), R), 1);  // same faces, same seed
  box_sdf(same_samples_rotated, R, kExt);
  SampleSet other_samples_rotated = sample(rotated(box(), R), 2);
  box_sdf(other_samples_rotated, R, kExt);
  const Signature sa = d3_signature(a);
  const float exact = signature_similarity(sa, d3_signature(same_samples_rotated));
  const float resampled = signature_similarity(sa, d3_signature(other_samples_rotated));
  EXPECT_GT(exact, 0.98f);
  EXPECT_GT(resampled, 0.9f);

  // A flat plate and a sphere, with SDF from the same rule, score clearly lower.
  const Vec3 plate_ext(0.8f, 0.8f, 0.05f);
  SampleSet plate = sample(make_box(kCentre - 0.5f * plate_ext, kCentre + 0.5f * plate_ext), 3);
  box_sdf(plate, I, plate_ext);
  SampleSet sphere = sample(make_sphere(kCentre, 0.3f, 3), 4);
  sphere.sdf.assign(static_cast<size_t>(sphere.size()), 0.75f);
  const float vs_plate = signature_similarity(sa, d3_signature(plate));
  const float vs_sphere = signature_similarity(sa, d3_signature(sphere));
  EXPECT_LT(vs_plate, resampled - 0.2f);
  EXPECT_LT(vs_sphere, resampled - 0.2f);
  std::printf("box vs rotated (same samples) %.4f, resampled %.4f, plate %.4f, sphere %.4f\n", exact, resampled,
              vs_plate, vs_sphere);
}

TEST(D3, RotationInvariantWithTheRealShapeDiameter) {
  const Eigen::Matrix3f R = some_rotation();
  const Mesh m0 = box(), m1 = rotated(box(), R);
  const Mesh sph = make_sphere(kCentre, 0.4f, 3);
  SampleSet a = sample(m0, 1), b = sample(m1, 2), c = sample(sph, 3);
  compute_shape_diameter(m0, a);
  compute_shape_diameter(m1, b);
  compute_shape_diameter(sph, c);
  const Signature sa = d3_signature(a), sb = d3_signature(b), sc = d3_signature(c);
  const float rot = signature_similarity(sa, sb), other = signature_similarity(sa, sc);
  std::printf("real SDF: box vs rotated box %.4f, box vs sphere %.4f\n", rot, other);
  EXPECT_GT(rot, 0.9f);
  EXPECT_LT(other, rot - 0.2f);
}

TEST(D3, DeterministicAndThreadIndependent) {
  SampleSet s = sample(box(), 5, 1500);
  box_sdf(s, Eigen::Matrix3f::Identity(), kExt);
  D3Options serial;
  serial.parallel = false;
  const std::vector<std::uint8_t> p = d3_signature(s).to_bytes();
  EXPECT_EQ(p, d3_signature(s, serial).to_bytes());
  EXPECT_EQ(p, d3_signature(s).to_bytes());
}

TEST(D3, PairSubsampling) {
  SampleSet s = sample(box(), 6, 3000);
  box_sdf(s, Eigen::Matrix3f::Identity(), kExt);
  const Signature full = d3_signature(s);
  D3Options sub;
  sub.max_pairs = 300000;
  const D3Result r1 = compute_d3(s, sub);
  EXPECT_NEAR(static_cast<double>(r1.pairs), 300000.0, 6000.0);
  sub.parallel = false;
  EXPECT_EQ(Signature::quantize(r1.pyramid).to_bytes(), d3_signature(s, sub).to_bytes());  // seeded
  sub.parallel = true;
  sub.seed = 99;
  const D3Result r2 = compute_d3(s, sub);
  const float s1 = signature_similarity(full, Signature::quantize(r1.pyramid));
  const float s2 = signature_similarity(full, Signature::quantize(r2.pyramid));
  EXPECT_GT(s1, 0.93f);
  EXPECT_GT(s2, 0.93f);
  EXPECT_LT(signature_similarity(Signature::quantize(r1.pyramid), Signature::quantize(r2.pyramid)), 0.99999f);
  // max_pairs above the number of pairs means all pairs.
  sub.max_pairs = 100000000;
  EXPECT_EQ(compute_d3(s, sub).pairs, 3000LL * 2999 / 2);
}

TEST(D3, DistanceNormalizations) {
  SampleSet s = sample(box(), 7, 1500);
  box_sdf(s, Eigen::Matrix3f::Identity(), kExt);
  SampleSet half = s;  // the same shape at half size
  for (int i = 0; i < half.size(); ++i) half.P.row(i) = (0.5f * (s.P.row(i).transpose() - kCentre) + kCentre).transpose();
  D3Options own;
  own.distance_normalization = DistanceNormalization::kMaxPairwise;
  const D3Result ra = compute_d3(s, own), rb = compute_d3(half, own);
  EXPECT_NEAR(ra.max_distance, 2 * rb.max_distance, 1e-4);
  EXPECT_LE(ra.max_distance, kExt.norm() + 1e-4f);
  EXPECT_GT(ra.max_distance, 0.95f * kExt.norm());
  EXPECT_GT(pyramid_similarity(ra.pyramid, rb.pyramid), 0.995f);  // scale invariant
  const D3Options paper = d3_paper_options();
  const float cube = pyramid_similarity(compute_d3(s, paper).pyramid, compute_d3(half, paper).pyramid);
  EXPECT_LT(cube, 0.8f);  // unit-cube diagonal (paper): scale matters
  // Every default channel is scale invariant (kMaxPairwise, relative SDF, centrality ratio).
  EXPECT_GT(pyramid_similarity(compute_d3(s).pyramid, compute_d3(half).pyramid), 0.995f);
  D3Options bbox;
  bbox.distance_normalization = DistanceNormalization::kBoundingBoxDiagonal;
  EXPECT_NEAR(compute_d3(s, bbox).max_distance, kExt.norm(), 0.02f);
  D3Options fixed;
  fixed.distance_normalization = DistanceNormalization::kFixed;
  fixed.fixed_max_distance = 0.25f;  // most pairs beyond: they pile up in the last bin
  EXPECT_FLOAT_EQ(compute_d3(s, fixed).max_distance, 0.25f);
  fixed.fixed_max_distance = -1;
  EXPECT_THROW(compute_d3(s, fixed), InputError);
}

TEST(D3, OtherResolutions) {
  SampleSet s = sample(box(), 8, 400);
  box_sdf(s, Eigen::Matrix3f::Identity(), kExt);
  for (int bins : {8, 64}) {
    D3Options o;
    o.bins = bins;
    const D3Result r = compute_d3(s, o);
    EXPECT_EQ(r.pyramid.base_bins, bins);
    EXPECT_EQ(r.pyramid.num_levels(), bins == 8 ? 4 : 7);
    EXPECT_EQ(r.pyramid.levels[0].size(), 3 * histogram_level_size(HistogramLayout::kSymmetricCube, bins));
    EXPECT_NEAR(level_sum(r.pyramid.levels[0]), 1.0, 1e-4);
  }
  // SDF values slightly outside [0, 1] are clamped, not rejected.
  s.sdf[0] = 1.2f;
  s.sdf[1] = -0.1f;
  EXPECT_NO_THROW(compute_d3(s));
}

TEST(D3, BadInputThrows) {
  SampleSet s = sample(box(), 9, 100);
  EXPECT_THROW(compute_d3(s), InputError);  // no SDF yet
  box_sdf(s, Eigen::Matrix3f::Identity(), kExt);
  SampleSet one = s;
  one.P.conservativeResize(1, 3);
  one.sdf.resize(1);
  EXPECT_THROW(compute_d3(one), InputError);
  SampleSet nan = s;
  nan.sdf[3] = NAN;
  EXPECT_THROW(compute_d3(nan), InputError);
  nan = s;
  nan.P(4, 1) = INFINITY;
  EXPECT_THROW(compute_d3(nan), InputError);
  for (int bins : {0, 3, 256}) {
    D3Options o;
    o.bins = bins;
    EXPECT_THROW(compute_d3(s, o), InputError) << bins;
  }
  D3Options o;
  o.own_bin_mass = 1.5f;
  EXPECT_THROW(compute_d3(s, o), InputError);
  o = {};
  o.max_pairs = -5;
  EXPECT_THROW(compute_d3(s, o), InputError);
  o = {};
  o.splat_radius = 9;
  EXPECT_THROW(compute_d3(s, o), InputError);
  o = {};
  o.channels.clear();
  EXPECT_THROW(compute_d3(s, o), InputError);
  o.channels.assign(9, D3Channel{});
  EXPECT_THROW(compute_d3(s, o), InputError);
  o = {};
  o.channels[1].weight = 0;
  EXPECT_THROW(compute_d3(s, o), InputError);
  o = {};
  o.channels[0].pair_weight_exponent = NAN;
  EXPECT_THROW(compute_d3(s, o), InputError);
  o = {};
  o.channels[2].descriptor = static_cast<D3Descriptor>(77);
  EXPECT_THROW(compute_d3(s, o), InputError);
  o = {};
  o.pair_weight_floor = 0;
  EXPECT_THROW(compute_d3(s, o), InputError);
  o = {};
  o.log_alpha = -1;
  EXPECT_THROW(compute_d3(s, o), InputError);
  o = {};
  o.log_range_percentile = 0.5f;
  EXPECT_THROW(compute_d3(s, o), InputError);
  o = {};
  o.centrality_scale = 0;
  EXPECT_THROW(compute_d3(s, o), InputError);
  EXPECT_THROW(d3_descriptor_values(one, D3Descriptor::kCentrality), InputError);
}

// Each channel of a multi-channel D3 is exactly the single-channel D3 of its descriptor,
// scaled to its share of the weights.
TEST(D3, ChannelsAreTheSingleChannelHistograms) {
  SampleSet s = sample(box(), 10, 800);
  box_sdf(s, Eigen::Matrix3f::Identity(), kExt);
  D3Options o;
  o.channels = {{D3Descriptor::kSdf, 1.0f, -1.0f}, {D3Descriptor::kSdfLogRange, 2.0f, 0.0f}, {D3Descriptor::kCentrality, 1.0f, 0.0f}};
  const HistogramPyramid all = compute_d3(s, o).pyramid;
  ASSERT_EQ(all.channels, 3);
  const double share[3] = {0.25, 0.5, 0.25};
  for (int c = 0; c < 3; ++c) {
    D3Options one = o;
    one.channels = {o.channels[static_cast<size_t>(c)]};
    const HistogramPyramid single = compute_d3(s, one).pyramid;
    ASSERT_EQ(single.channels, 1);
    for (int l = 0; l < all.num_levels(); ++l) {
      const size_t n = single.levels[static_cast<size_t>(l)].size();
      EXPECT_NEAR(channel_mass(all, l, c), share[c], 1e-4);
      double err = 0;
      for (size_t k = 0; k < n; ++k)
        err = std::max(err, std::abs(all.levels[static_cast<size_t>(l)][c * n + k] - share[c] * single.levels[static_cast<size_t>(l)][k]));
      EXPECT_LT(err, 1e-6) << "channel " << c << " level " << l;
    }
  }
  // The paper's channel alone, unweighted, is the paper's D3 up to the distance divisor.
  D3Options p = d3_paper_options();
  p.distance_normalization = DistanceNormalization::kMaxPairwise;
  D3Options q = p;
  q.channels = {{D3Descriptor::kSdf, 5.0f, 0.0f}};
  EXPECT_GT(pyramid_similarity(compute_d3(s, p).pyramid, compute_d3(s, q).pyramid), 0.99999f);
}

TEST(D3, DescriptorValues) {
  SampleSet s = sample(box(), 11, 1000);
  box_sdf(s, Eigen::Matrix3f::Identity(), kExt);
  D3Options o;
  const std::vector<float> sdf = d3_descriptor_values(s, D3Descriptor::kSdf, o);
  for (int i = 0; i < s.size(); ++i) EXPECT_FLOAT_EQ(sdf[static_cast<size_t>(i)], s.sdf[static_cast<size_t>(i)]);
  // Log range: in [0, 1], monotone in the SDF, reaching 0 and 1 (min / max with percentile 0),
  // and unchanged when every SDF value is scaled (relative thickness).
  o.log_range_percentile = 0;
  const std::vector<float> lr = d3_descriptor_values(s, D3Descriptor::kSdfLogRange, o);
  SampleSet thin = s;
  for (float& v : thin.sdf) v *= 0.5f;
  const std::vector<float> lr_thin = d3_descriptor_values(thin, D3Descriptor::kSdfLogRange, o);
  float lo = 1, hi = 0;
  for (int i = 0; i < s.size(); ++i) {
    const size_t a = static_cast<size_t>(i);
    EXPECT_GE(lr[a], 0.0f);
    EXPECT_LE(lr[a], 1.0f);
    EXPECT_NEAR(lr[a], lr_thin[a], 1e-5);
    lo = std::min(lo, lr[a]);
    hi = std::max(hi, lr[a]);
    const size_t b = static_cast<size_t>((i * 7 + 3) % s.size());
    if (s.sdf[a] < s.sdf[b]) {
      EXPECT_LE(lr[a], lr[b]);
    }
  }
  EXPECT_FLOAT_EQ(lo, 0.0f);
  EXPECT_FLOAT_EQ(hi, 1.0f);
  // Constant SDF: no range, every value 0 (no division by zero).
  SampleSet flat = s;
  flat.sdf.assign(flat.sdf.size(), 0.3f);
  for (float v : d3_descriptor_values(flat, D3Descriptor::kSdfLogRange, o)) EXPECT_EQ(v, 0.0f);
  // Centrality: averages to centrality_scale when nothing is clamped, higher at the box's
  // corners than at the centres of its largest faces, and scale invariant.
  const std::vector<float> ce = d3_descriptor_values(s, D3Descriptor::kCentrality, o);
  EXPECT_NEAR(std::accumulate(ce.begin(), ce.end(), 0.0) / ce.size(), o.centrality_scale, 1e-3);
  SampleSet half = s;
  for (int i = 0; i < half.size(); ++i) half.P.row(i) = (0.5f * (s.P.row(i).transpose() - kCentre) + kCentre).transpose();
  const std::vector<float> ce_half = d3_descriptor_values(half, D3Descriptor::kCentrality, o);
  int corner = 0, middle = 0;
  for (int i = 0; i < s.size(); ++i) {
    EXPECT_NEAR(ce[static_cast<size_t>(i)], ce_half[static_cast<size_t>(i)], 1e-4);
    const Vec3 r = (s.P.row(i).transpose() - kCentre).cwiseAbs().cwiseQuotient(0.5f * kExt);
    if (r.minCoeff() > 0.8f) corner = i;                        // near a corner
    if (r.x() < 0.1f && r.y() < 0.1f) middle = i;               // centre of a z face
  }
  EXPECT_GT(ce[static_cast<size_t>(corner)], ce[static_cast<size_t>(middle)] + 0.05f);
}

// Pair weights (max(x_i, f) max(x_j, f))^e: with e = -1 thin samples weigh more.
TEST(D3, InverseThicknessPairWeighting) {
  SampleSet s = sample(box(), 12, 1000);
  s.sdf.resize(static_cast<size_t>(s.size()));
  for (int i = 0; i < s.size(); ++i) s.sdf[static_cast<size_t>(i)] = i % 4 == 0 ? 0.8f : 0.1f;  // 1/4 thick
  D3Options plain = d3_paper_options(), inverse = plain;
  inverse.channels[0].pair_weight_exponent = -1;
  const HistogramPyramid a = compute_d3(s, plain).pyramid, b = compute_d3(s, inverse).pyramid;
  // Coarsest level with SDF resolution 2: row (0, 0) holds the thin-thin pairs (SDF < 0.5).
  const int l = a.num_levels() - 2;  // res 2
  const double thin_plain = a.levels[static_cast<size_t>(l)][0] + a.levels[static_cast<size_t>(l)][1];
  const double thin_inverse = b.levels[static_cast<size_t>(l)][0] + b.levels[static_cast<size_t>(l)][1];
  EXPECT_NEAR(thin_plain, 0.75 * 0.75, 0.02);
  // Weights 1/0.1 vs 1/0.8 (at sub-bin centres): thin-thin pairs gain a factor of ~64 over
  // thick-thick ones: 0.5625 * 64 / (0.5625 * 64 + 2 * 0.1875 * 8 + 0.0625) ~ 0.92.
  EXPECT_GT(thin_inverse, 0.88);
  EXPECT_LT(thin_inverse, 0.96);
}

}  // namespace
}  // namespace inspire
