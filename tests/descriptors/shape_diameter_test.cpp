#include "descriptors/shape_diameter.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "core/error.h"
#include "sampling/sample_surface.h"
#include "test_util.h"


namespace inspire {
namespace {

using test::make_box;
using test::make_sphere;
using test::merge;

float median(std::vector<float> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0f : v[v.size() / 2];
}

float quantile(std::vector<float> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0f : v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

// Independent re-statement of Shapira's estimator for lengths x and weights w: keep lengths
// within one standard deviation of the median, weighted mean of the rest.
double shapira_estimate(const std::vector<double>& x, const std::vector<double>& w) {
  std::vector<double> s = x;
  std::sort(s.begin(), s.end());
  const size_t n = s.size();
  const double med = n % 2 ? s[n / 2] : 0.5 * (s[n / 2 - 1] + s[n / 2]);
  double mean = 0;
  for (double v : x) mean += v;
  mean /= static_cast<double>(n);
  double var = 0;
  for (double v : x) var += (v - mean) * (v - mean);
  const double sd = std::sqrt(var / static_cast<double>(n));
  double sw = 0, swx = 0;
  for (size_t i = 0; i < n; ++i)
    if (std::abs(x[i] - med) <= sd + 1e-12) sw += w[i], swx += w[i] * x[i];
  return swx / sw;
}

// Expected raw SDF on an ideal sphere (chord at angle t from the normal: D cos t) and on the
// middle of an infinite slab of thickness h (ray at angle t crosses h / cos t), as fractions of
// D and h, from the cone's angles alone.
double expected_factor(bool slab) {
  const auto cone = shape_diameter_cone();
  std::vector<double> x, w;
  for (const auto& r : cone) {
    const double c = std::cos(static_cast<double>(r.angle));
    x.push_back(slab ? 1.0 / c : c);
    w.push_back(1.0 / static_cast<double>(r.angle));
  }
  return shapira_estimate(x, w);
}

// Flips (reverses the winding of) a seeded random share of the faces; returns which.
std::vector<char> flip_faces(Mesh& m, double share, unsigned seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution coin(share);
  std::vector<char> flipped(static_cast<size_t>(m.num_faces()), 0);
  for (int f = 0; f < m.num_faces(); ++f)
    if (coin(rng)) {
      std::swap(m.F(f, 1), m.F(f, 2));
      flipped[static_cast<size_t>(f)] = 1;
    }
  return flipped;
}

// The same sample points on a re-oriented copy of the mesh: normals as sample_surface would give
// them on that copy (the flipped faces' normals).
SampleSet resample_normals(const SampleSet& s, const Mesh& m) {
  SampleSet out = s;
  const MatX3f fn = face_normals(m);
  for (int i = 0; i < s.size(); ++i) out.N.row(i) = fn.row(s.face[static_cast<size_t>(i)]);
  out.sdf.clear();
  return out;
}

void expect_valid(const SampleSet& s, const ShapeDiameterResult& r) {
  ASSERT_EQ(static_cast<int>(s.sdf.size()), s.size());
  ASSERT_EQ(static_cast<int>(r.raw.size()), s.size());
  for (int i = 0; i < s.size(); ++i) {
    ASSERT_TRUE(std::isfinite(s.sdf[static_cast<size_t>(i)])) << i;
    ASSERT_TRUE(std::isfinite(r.raw[static_cast<size_t>(i)])) << i;
    EXPECT_GE(s.sdf[static_cast<size_t>(i)], 0.0f);
    EXPECT_LE(s.sdf[static_cast<size_t>(i)], 1.0f);
    EXPECT_GE(r.raw[static_cast<size_t>(i)], 0.0f);
  }
}

// Relative per-sample differences |a - b| / b over samples where b > 0.
std::vector<float> rel_diff(const std::vector<float>& a, const std::vector<float>& b) {
  std::vector<float> d;
  for (size_t i = 0; i < a.size(); ++i)
    if (b[i] > 0) d.push_back(std::abs(a[i] - b[i]) / b[i]);
  return d;
}

TEST(ShapeDiameterCone, RaysFillTheConeInnermostFirst) {
  const auto cone = shape_diameter_cone();
  ASSERT_EQ(cone.size(), 30u);
  const float half = 60.0f * std::numbers::pi_v<float> / 180.0f;
  for (size_t i = 0; i < cone.size(); ++i) {
    EXPECT_NEAR(cone[i].dir.norm(), 1.0f, 1e-5f);
    EXPECT_NEAR(std::acos(cone[i].dir.z()), cone[i].angle, 1e-4f);
    EXPECT_GT(cone[i].angle, 0.0f);
    EXPECT_LT(cone[i].angle, half);
    EXPECT_NEAR(cone[i].weight, 1.0f / cone[i].angle, 1e-4f);
    if (i > 0) {
      EXPECT_GT(cone[i].angle, cone[i - 1].angle);
    }
  }
  EXPECT_GT(cone.back().angle, 0.9f * half);  // reaches the rim
  // Roughly balanced around the axis.
  Vec3 sum = Vec3::Zero();
  for (const auto& r : cone) sum += r.dir;
  EXPECT_LT(std::hypot(sum.x(), sum.y()) / 30.0f, 0.05f);
}

TEST(ShapeDiameterCone, SphereFactorMatchesAnIndependentComputation) {
  const float f = shape_diameter_sphere_factor();
  EXPECT_NEAR(f, expected_factor(false), 1e-4);
  // cos t lies in [0.5, 1] for t <= 60 degrees: the cone biases a sphere's SDF low.
  EXPECT_GT(f, 0.6f);
  EXPECT_LT(f, 0.9f);
  ShapeDiameterOptions no_reject;
  no_reject.reject_outliers = false;
  EXPECT_GT(shape_diameter_sphere_factor(no_reject), 0.5f);
}

TEST(ShapeDiameter, SphereGivesTheConeWeightedDiameter) {
  const float r = 0.5f;
  const Mesh sphere = make_sphere(Vec3(0.5f, 0.5f, 0.5f), r, 4);  // 5120 faces
  SampleSet s = sample_surface(sphere, {.count = 600, .seed = 3});
  const ShapeDiameterResult res = compute_shape_diameter(sphere, s);
  expect_valid(s, res);
  const float expected = static_cast<float>(expected_factor(false)) * 2.0f * r;
  const std::vector<float> d = rel_diff(res.raw, std::vector<float>(res.raw.size(), expected));
  EXPECT_LT(median(d), 0.01f);
  EXPECT_LT(quantile(d, 0.95), 0.03f);
  EXPECT_EQ(res.filled, 0);
  EXPECT_EQ(res.undecided, 0);
  EXPECT_EQ(res.flipped, 0);  // make_sphere is outward-facing and parity found it
  EXPECT_TRUE(res.orientation_trusted);
  for (signed char v : res.inward) EXPECT_EQ(v, -1);
  // Normalized by the diameter (2r).
  EXPECT_NEAR(res.normalizer, 2.0f * r, 0.01f);
  EXPECT_NEAR(median(s.sdf), expected / (2.0f * r), 0.01f);
}

TEST(ShapeDiameter, ThinBoxGivesItsThicknessInTheMiddle) {
  const float h = 0.04f;
  const Mesh box = make_box(Vec3(0, 0, 0), Vec3(1, 1, h));
  SampleSet s = sample_surface(box, {.count = 3000, .seed = 5});
  const ShapeDiameterResult res = compute_shape_diameter(box, s);
  expect_valid(s, res);
  // Rays at angle t cross the slab in h / cos t, so the estimate is a fixed multiple of h.
  const float expected = static_cast<float>(expected_factor(true)) * h;
  EXPECT_GT(expected, h);
  EXPECT_LT(expected, 1.6f * h);
  std::vector<float> mid;
  for (int i = 0; i < s.size(); ++i) {
    const Vec3 p = s.P.row(i).transpose();
    if (std::abs(s.N(i, 2)) > 0.9f && std::abs(p.x() - 0.5f) < 0.35f && std::abs(p.y() - 0.5f) < 0.35f)
      mid.push_back(res.raw[static_cast<size_t>(i)]);
  }
  ASSERT_GT(mid.size(), 500u);
  for (float v : mid) EXPECT_NEAR(v, expected, 0.02f * expected);
  // Everywhere the thickness is far below the box's size.
  EXPECT_LT(median(res.raw), 2.0f * h);
}

// A shape with parts of different thickness, as one soup of disjoint closed pieces.
Mesh test_shape() {
  Mesh m = make_sphere(Vec3(0.25f, 0.5f, 0.5f), 0.2f, 3);
  m = merge(m, make_box(Vec3(0.5f, 0.1f, 0.45f), Vec3(0.95f, 0.9f, 0.5f)));   // plate
  m = merge(m, make_box(Vec3(0.6f, 0.4f, 0.55f), Vec3(0.9f, 0.55f, 0.95f)));  // post
  m = merge(m, make_sphere(Vec3(0.2f, 0.2f, 0.1f), 0.08f, 2));
  return m;
}

TEST(ShapeDiameter, RandomlyFlippedFacesGiveNearlyTheSameSdf) {
  const Mesh mesh = test_shape();
  SampleSet s = sample_surface(mesh, {.count = 2000, .seed = 9});
  const ShapeDiameterResult ref = compute_shape_diameter(mesh, s);
  expect_valid(s, ref);
  EXPECT_EQ(ref.flipped, 0);

  Mesh flipped = mesh;
  const std::vector<char> which = flip_faces(flipped, 0.3, 17);
  SampleSet sf = resample_normals(s, flipped);
  const ShapeDiameterResult got = compute_shape_diameter(flipped, sf);
  expect_valid(sf, got);

  int on_flipped = 0;
  for (int i = 0; i < s.size(); ++i) {
    const bool f = which[static_cast<size_t>(s.face[static_cast<size_t>(i)])];
    on_flipped += f;
    // The inside was found on the other side of exactly the flipped samples' normals.
    if (ref.inward[static_cast<size_t>(i)] != 0) {
      EXPECT_EQ(got.inward[static_cast<size_t>(i)], f ? -ref.inward[static_cast<size_t>(i)] : ref.inward[static_cast<size_t>(i)]) << i;
    }
  }
  EXPECT_EQ(got.flipped, on_flipped);
  EXPECT_GT(on_flipped, 400);
  EXPECT_FALSE(got.orientation_trusted);  // 30% flipped: orientation is ignored

  const std::vector<float> d = rel_diff(got.raw, ref.raw);
  EXPECT_LT(median(d), 0.03f);
  EXPECT_LT(quantile(d, 0.9), 0.05f);
  std::vector<float> dn;
  for (size_t i = 0; i < s.sdf.size(); ++i) dn.push_back(std::abs(sf.sdf[i] - s.sdf[i]));
  EXPECT_LT(median(dn), 0.01f);
}

TEST(ShapeDiameter, InsideOutMeshGivesTheSameSdf) {
  const Mesh mesh = test_shape();
  SampleSet s = sample_surface(mesh, {.count = 800, .seed = 2});
  const ShapeDiameterResult ref = compute_shape_diameter(mesh, s);
  Mesh inv = mesh;
  flip_faces(inv, 1.0, 1);
  SampleSet si = resample_normals(s, inv);
  const ShapeDiameterResult got = compute_shape_diameter(inv, si);
  expect_valid(si, got);
  EXPECT_TRUE(got.orientation_trusted);  // consistently inside-out is still consistent
  EXPECT_EQ(got.flipped, s.size());
  EXPECT_LT(median(rel_diff(got.raw, ref.raw)), 1e-3f);
}

TEST(ShapeDiameter, OrientNormalsPointsThemOutward) {
  Mesh m = make_sphere(Vec3(0, 0, 0), 1.0f, 3);
  flip_faces(m, 0.5, 4);
  SampleSet s = sample_surface(m, {.count = 500, .seed = 1});
  ShapeDiameterOptions o;
  o.orient_normals = true;
  compute_shape_diameter(m, s, o);
  for (int i = 0; i < s.size(); ++i) EXPECT_GT(s.N.row(i).dot(s.P.row(i)), 0.0f) << i;
}

TEST(ShapeDiameter, DuplicatedAndInteriorPartsGiveNoNaN) {
  // An outer sphere, a hidden sphere inside it, and an exact duplicate of a box (coincident faces).
  Mesh m = make_sphere(Vec3(0.5f, 0.5f, 0.5f), 0.5f, 3);
  m = merge(m, make_sphere(Vec3(0.5f, 0.5f, 0.5f), 0.15f, 2));
  const Mesh box = make_box(Vec3(1.2f, 0.0f, 0.0f), Vec3(2.2f, 1.0f, 0.1f));
  m = merge(m, box);
  m = merge(m, box);
  for (SdfHitRule rule : {SdfHitRule::kAuto, SdfHitRule::kFirstHit, SdfHitRule::kFirstBackFacing}) {
    SampleSet s = sample_surface(m, {.count = 1500, .seed = 8});
    ShapeDiameterOptions o;
    o.hit_rule = rule;
    const ShapeDiameterResult res = compute_shape_diameter(m, s, o);
    expect_valid(s, res);
    // The duplicated box's own thickness (0.1) is still found through its coincident copy.
    std::vector<float> top;
    for (int i = 0; i < s.size(); ++i)
      if (s.face[static_cast<size_t>(i)] >= m.num_faces() - 24 && std::abs(s.N(i, 2)) > 0.9f &&
          std::abs(s.P(i, 0) - 1.7f) < 0.25f && std::abs(s.P(i, 1) - 0.5f) < 0.25f)
        top.push_back(res.raw[static_cast<size_t>(i)]);
    ASSERT_GT(top.size(), 5u);
    EXPECT_NEAR(median(top), 0.1f * static_cast<float>(expected_factor(true)), 0.01f);
  }
}

TEST(ShapeDiameter, BackFacingRulePassesThroughInteriorParts) {
  // A closed box with a small sphere hidden inside, consistently oriented: from the floor,
  // Shapira's rule skips the sphere's front and stops at its back; the first-hit rule stops
  // at the front.
  Mesh m = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  m = merge(m, make_sphere(Vec3(0.5f, 0.5f, 0.5f), 0.25f, 3));
  SampleSet base;
  base.P.resize(1, 3);
  base.N.resize(1, 3);
  base.P.row(0) = Vec3(0.5f, 0.5f, 0.0f).transpose();
  base.N.row(0) = Vec3(0, 0, -1).transpose();
  base.face = {0};  // the z = 0 quad's first triangle covers (0.5, 0.5)? find it below
  const MatX3f fn = face_normals(m);
  for (int f = 0; f < 12; ++f)
    if (fn(f, 2) < -0.9f) {
      base.face = {f};
      break;
    }
  ShapeDiameterOptions first, back;
  first.hit_rule = SdfHitRule::kFirstHit;
  back.hit_rule = SdfHitRule::kFirstBackFacing;
  back.reject_outliers = first.reject_outliers = false;
  back.rays = first.rays = 3;  // near-axis rays only, all through the sphere
  back.cone_angle_deg = first.cone_angle_deg = 10.0f;
  SampleSet a = base, b = base;
  const float ra = compute_shape_diameter(m, a, first).raw[0];
  const float rb = compute_shape_diameter(m, b, back).raw[0];
  EXPECT_NEAR(ra, 0.25f, 0.01f);
  EXPECT_NEAR(rb, 0.75f, 0.01f);
}

TEST(ShapeDiameter, OpenMeshesAndEscapingRaysGiveFiniteValues) {
  // A lone square: nothing to hit on either side.
  Mesh quad;
  quad.V.resize(4, 3);
  quad.V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  quad.F.resize(2, 3);
  quad.F << 0, 1, 2, 0, 2, 3;
  quad.face_node = {0, 0};
  quad.nodes = {"quad"};
  SampleSet s = sample_surface(quad, {.count = 100, .seed = 1});
  ShapeDiameterResult res = compute_shape_diameter(quad, s);
  expect_valid(s, res);
  EXPECT_EQ(res.filled, 100);
  for (float v : res.raw) EXPECT_EQ(v, 0.0f);

  // An open-topped box (a cup): every sample still gets a value.
  Mesh cup = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  const MatX3f fn = face_normals(cup);
  Mesh open = cup;
  int kept = 0;
  for (int f = 0; f < cup.num_faces(); ++f)
    if (fn(f, 2) < 0.9f) open.F.row(kept++) = cup.F.row(f);
  open.F.conservativeResize(kept, 3);
  open.face_node.assign(static_cast<size_t>(kept), 0);
  s = sample_surface(open, {.count = 500, .seed = 2});
  res = compute_shape_diameter(open, s);
  expect_valid(s, res);
  EXPECT_EQ(res.filled, 0);
}

TEST(ShapeDiameter, NormalizationsStayInRange) {
  const Mesh mesh = test_shape();
  for (SdfNormalization nm : {SdfNormalization::kDiameter, SdfNormalization::kBoundingBoxDiagonal, SdfNormalization::kLogMinMax}) {
    SampleSet s = sample_surface(mesh, {.count = 600, .seed = 4});
    ShapeDiameterOptions o;
    o.normalization = nm;
    const ShapeDiameterResult res = compute_shape_diameter(mesh, s, o);
    expect_valid(s, res);
    if (nm == SdfNormalization::kLogMinMax) {
      EXPECT_FLOAT_EQ(*std::min_element(s.sdf.begin(), s.sdf.end()), 0.0f);
      EXPECT_FLOAT_EQ(*std::max_element(s.sdf.begin(), s.sdf.end()), 1.0f);
    } else {
      for (int i = 0; i < s.size(); ++i)
        EXPECT_NEAR(s.sdf[static_cast<size_t>(i)], res.raw[static_cast<size_t>(i)] / res.normalizer, 1e-5f);
    }
  }
}

TEST(ShapeDiameter, SmoothingKeepsRangeAndReducesNoise) {
  const Mesh mesh = test_shape();
  SampleSet a = sample_surface(mesh, {.count = 1500, .seed = 6});
  SampleSet b = a;
  const ShapeDiameterResult plain = compute_shape_diameter(mesh, a);
  ShapeDiameterOptions o;
  o.smooth_neighbors = 12;
  const ShapeDiameterResult smooth = compute_shape_diameter(mesh, b, o);
  expect_valid(b, smooth);
  // Sum of squared differences between each sample and its nearest neighbours' mean falls.
  auto roughness = [&](const std::vector<float>& x) {
    double acc = 0;
    for (int i = 0; i < a.size(); ++i) {
      float best = 1e9f;
      int bj = i;
      for (int j = 0; j < a.size(); ++j) {
        const float d = (a.P.row(i) - a.P.row(j)).squaredNorm();
        if (j != i && d < best) best = d, bj = j;
      }
      acc += std::pow(x[static_cast<size_t>(i)] - x[static_cast<size_t>(bj)], 2.0);
    }
    return acc;
  };
  EXPECT_LT(roughness(smooth.raw), roughness(plain.raw));
  // Thickness levels survive: the plate stays far thinner than the big sphere.
  EXPECT_LT(quantile(smooth.raw, 0.1), 0.5f * quantile(smooth.raw, 0.9));
}

TEST(ShapeDiameter, MeshDiameter) {
  EXPECT_NEAR(mesh_diameter(make_box(Vec3(0, 0, 0), Vec3(1, 2, 3))), std::sqrt(14.0f), 1e-5f);
  EXPECT_NEAR(mesh_diameter(make_sphere(Vec3(1, 2, 3), 0.5f, 3)), 1.0f, 0.005f);
  EXPECT_EQ(mesh_diameter(Mesh{}), 0.0f);
  // A long thin rotated bar: diameter = its space diagonal, whatever the direction.
  Mesh bar = make_box(Vec3(0, 0, 0), Vec3(3, 0.1f, 0.2f));
  const Eigen::Matrix3f rot = Eigen::AngleAxisf(0.7f, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  for (int i = 0; i < bar.num_vertices(); ++i) bar.V.row(i) = (rot * bar.V.row(i).transpose()).transpose();
  EXPECT_NEAR(mesh_diameter(bar), std::sqrt(9.0f + 0.01f + 0.04f), 1e-4f);
}

TEST(ShapeDiameter, BadInputThrows) {
  const Mesh box = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  SampleSet s = sample_surface(box, {.count = 10, .seed = 1});
  SampleSet bad = s;
  bad.face.pop_back();
  EXPECT_THROW(compute_shape_diameter(box, bad), InputError);
  bad = s;
  bad.face[3] = 12;
  EXPECT_THROW(compute_shape_diameter(box, bad), InputError);
  bad = s;
  bad.P(2, 0) = std::nanf("");
  EXPECT_THROW(compute_shape_diameter(box, bad), InputError);
  ShapeDiameterOptions o;
  o.cone_angle_deg = 180.0f;
  EXPECT_THROW(compute_shape_diameter(box, s, o), InputError);
  o = {};
  o.rays = 0;
  EXPECT_THROW(compute_shape_diameter(box, s, o), InputError);
  const RayScene other(make_sphere(Vec3(0, 0, 0), 1.0f, 1));
  EXPECT_THROW(compute_shape_diameter(box, other, s), InputError);
  // A sample with a zero normal is not an error: its face normal is used.
  s.N.row(0).setZero();
  const ShapeDiameterResult r = compute_shape_diameter(box, s);
  expect_valid(s, r);
  EXPECT_EQ(r.filled, 0);
  SampleSet none;
  EXPECT_TRUE(compute_shape_diameter(box, none).raw.empty());
}

// Tiny OFF reader for the real-data test (this test links no loader).
bool read_off(const std::filesystem::path& p, Mesh& m) {
  std::ifstream in(p);
  std::string tok;
  if (!(in >> tok) || tok.rfind("OFF", 0) != 0) return false;
  long nv = 0, nf = 0, ne = 0;
  if (tok.size() > 3) {
    std::istringstream rest(tok.substr(3));
    rest >> nv;
    in >> nf >> ne;
  } else {
    in >> nv >> nf >> ne;
  }
  m.V.resize(nv, 3);
  for (long i = 0; i < nv; ++i) in >> m.V(i, 0) >> m.V(i, 1) >> m.V(i, 2);
  std::vector<Eigen::Vector3i> tris;
  for (long f = 0; f < nf; ++f) {
    int k = 0;
    in >> k;
    std::vector<int> idx(static_cast<size_t>(k));
    for (auto& x : idx) in >> x;
    for (int j = 1; j + 1 < k; ++j) tris.push_back({idx[0], idx[static_cast<size_t>(j)], idx[static_cast<size_t>(j) + 1]});
  }
  m.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (size_t i = 0; i < tris.size(); ++i) m.F.row(static_cast<Eigen::Index>(i)) = tris[i];
  m.face_node.assign(tris.size(), 0);
  m.nodes = {"off"};
  return static_cast<bool>(in) && nf > 0;
}

TEST(ShapeDiameter, RealModelsAreRobustToFlippedFaces) {
  const auto dir = test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "labeled PSB not available";
  int tested = 0;
  for (const char* rel : {"Chair/101.off", "Airplane/61.off", "Hand/181.off", "Cup/21.off", "Octopus/121.off"}) {
    Mesh m;
    if (!read_off(*dir / rel, m)) continue;
    ++tested;
    SampleSet s = sample_surface(m, {.count = 3000, .seed = 1});
    const ShapeDiameterResult ref = compute_shape_diameter(m, s);
    expect_valid(s, ref);
    Mesh f = m;
    flip_faces(f, 0.3, 23);
    SampleSet sf = resample_normals(s, f);
    const ShapeDiameterResult got = compute_shape_diameter(f, sf);
    expect_valid(sf, got);
    const std::vector<float> d = rel_diff(got.raw, ref.raw);
    EXPECT_LT(median(d), 0.03f) << rel;
    std::vector<float> dn;
    for (size_t i = 0; i < s.sdf.size(); ++i) dn.push_back(std::abs(sf.sdf[i] - s.sdf[i]));
    EXPECT_LT(median(dn), 0.005f) << rel;
    std::printf("  %-16s faces %6d  agreement %.3f trusted %d  undecided %4d filled %3d  median sdf %.4f  "
                "flip: median rel diff %.4f, p90 %.4f\n",
                rel, m.num_faces(), ref.orientation_agreement, ref.orientation_trusted, ref.undecided, ref.filled,
                median(s.sdf), median(d), quantile(d, 0.9));
  }
  if (tested == 0) GTEST_SKIP() << "no model found";
}

}  // namespace
}  // namespace inspire
