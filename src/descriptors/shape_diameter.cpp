#include "descriptors/shape_diameter.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <string>

#include "core/error.h"
#include "geometry/knn.h"

namespace inspire {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

void validate(const ShapeDiameterOptions& o) {
  if (!(o.cone_angle_deg > 0.0f && o.cone_angle_deg < 180.0f))
    throw InputError("shape diameter options: cone_angle_deg must be in (0, 180), got " +
                     std::to_string(o.cone_angle_deg));
  if (o.rays < 1) throw InputError("shape diameter options: rays must be >= 1, got " + std::to_string(o.rays));
  if (o.parity_rays < 0)
    throw InputError("shape diameter options: parity_rays must be >= 0, got " + std::to_string(o.parity_rays));
  if (!(o.origin_offset >= 0.0f) || !std::isfinite(o.origin_offset))
    throw InputError("shape diameter options: origin_offset must be finite and >= 0");
  if (o.smooth_neighbors < 0) throw InputError("shape diameter options: smooth_neighbors must be >= 0");
  if (o.normalization == SdfNormalization::kLogMinMax && !(o.log_alpha > 0.0f))
    throw InputError("shape diameter options: log_alpha must be > 0");
}

// Orthonormal tangent frame (t, b) of a unit axis a (Duff et al. 2017, "Building an
// orthonormal basis, revisited"); a deterministic function of a, so the cone of -a is the same
// whatever the sample's stored orientation.
void frame(const Vec3& a, Vec3& t, Vec3& b) {
  const float sign = std::copysign(1.0f, a.z());
  const float k = -1.0f / (sign + a.z());
  const float xy = a.x() * a.y() * k;
  t = Vec3(1.0f + sign * a.x() * a.x() * k, sign * xy, -sign * a.x());
  b = Vec3(xy, sign + a.y() * a.y() * k, -a.y());
}

// Shapira's estimator: drop lengths more than one standard deviation from the median, then the
// weighted mean of the rest. `x` is reordered. NaN when n == 0.
float robust_mean(float* x, float* w, int n, bool reject, float* scratch) {
  if (n <= 0) return kNaN;
  if (n == 1) return x[0];
  bool keep_all = !reject;
  float lo = -std::numeric_limits<float>::infinity(), hi = std::numeric_limits<float>::infinity();
  if (!keep_all) {
    std::copy(x, x + n, scratch);
    const int h = n / 2;
    std::nth_element(scratch, scratch + h, scratch + n);
    float med = scratch[h];
    if (n % 2 == 0) med = 0.5f * (med + *std::max_element(scratch, scratch + h));
    double mean = 0.0;
    for (int i = 0; i < n; ++i) mean += x[i];
    mean /= n;
    double var = 0.0;
    for (int i = 0; i < n; ++i) var += (x[i] - mean) * (x[i] - mean);
    const float sd = static_cast<float>(std::sqrt(var / n));
    lo = med - sd;
    hi = med + sd;
  }
  double sw = 0.0, swx = 0.0;
  for (int i = 0; i < n; ++i)
    if (x[i] >= lo && x[i] <= hi) {
      sw += w[i];
      swx += static_cast<double>(w[i]) * x[i];
    }
  if (!(sw > 0.0)) {  // cannot happen (the median is always kept), but never divide by zero
    sw = 0.0;
    swx = 0.0;
    for (int i = 0; i < n; ++i) {
      sw += w[i];
      swx += static_cast<double>(w[i]) * x[i];
    }
  }
  return static_cast<float>(swx / sw);
}

// Per-thread scratch for one sample's cones.
struct Scratch {
  std::vector<Ray> rays;
  std::vector<RayHit> hits;
  std::vector<float> len, wt, tmp;
  explicit Scratch(int k)
      : rays(static_cast<size_t>(k)), hits(static_cast<size_t>(k)), len(static_cast<size_t>(k)),
        wt(static_cast<size_t>(k)), tmp(static_cast<size_t>(k)) {}
};

struct ConeResult {
  int hits = 0;
  float value = kNaN;
};

// Spreads the bits of a 10-bit integer three apart (for 30-bit Morton codes).
std::uint32_t spread_bits(std::uint32_t x) {
  x &= 0x3FFu;
  x = (x | (x << 16)) & 0x030000FFu;
  x = (x | (x << 8)) & 0x0300F00Fu;
  x = (x | (x << 4)) & 0x030C30C3u;
  x = (x | (x << 2)) & 0x09249249u;
  return x;
}

// Sample indices in Morton (Z-curve) order of their positions, so consecutive samples' rays
// touch the same parts of the BVH (better cache reuse than sample_surface's random order).
std::vector<int> morton_order(const MatX3f& P, const Vec3& lo, const Vec3& hi) {
  const int n = static_cast<int>(P.rows());
  const Vec3 ext = (hi - lo).cwiseMax(Vec3::Constant(1e-20f));
  std::vector<std::pair<std::uint32_t, int>> key(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    std::uint32_t c = 0;
    for (int a = 0; a < 3; ++a) {
      const float u = std::clamp((P(i, a) - lo[a]) / ext[a], 0.0f, 1.0f);
      c |= spread_bits(static_cast<std::uint32_t>(u * 1023.0f)) << a;
    }
    key[static_cast<size_t>(i)] = {c, i};
  }
  std::sort(key.begin(), key.end());
  std::vector<int> order(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) order[static_cast<size_t>(i)] = key[static_cast<size_t>(i)].second;
  return order;
}

template <class Fn>
void for_range(int n, bool parallel, int grain, Fn&& fn) {
  if (parallel) {
    tbb::parallel_for(tbb::blocked_range<int>(0, n, grain),
                      [&](const tbb::blocked_range<int>& r) { fn(r.begin(), r.end()); });
  } else {
    fn(0, n);
  }
}

}  // namespace

std::vector<SdfConeRay> shape_diameter_cone(const ShapeDiameterOptions& options) {
  validate(options);
  const int k = options.rays;
  const double half = 0.5 * options.cone_angle_deg * std::numbers::pi / 180.0;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  std::vector<SdfConeRay> cone(static_cast<size_t>(k));
  for (int i = 0; i < k; ++i) {
    // Equal solid angle per ray: cos(theta) uniform in [cos(half), 1], at stratum centres.
    const double c = 1.0 - (1.0 - std::cos(half)) * (i + 0.5) / k;
    const double s = std::sqrt(std::max(0.0, 1.0 - c * c));
    const double phi = golden * i;
    SdfConeRay& r = cone[static_cast<size_t>(i)];
    r.dir = Vec3(static_cast<float>(s * std::cos(phi)), static_cast<float>(s * std::sin(phi)), static_cast<float>(c));
    r.angle = static_cast<float>(std::acos(c));
    r.weight = 1.0f / r.angle;
  }
  return cone;
}

float shape_diameter_sphere_factor(const ShapeDiameterOptions& options) {
  const std::vector<SdfConeRay> cone = shape_diameter_cone(options);
  const int k = static_cast<int>(cone.size());
  std::vector<float> x(cone.size()), w(cone.size()), tmp(cone.size());
  for (int i = 0; i < k; ++i) {
    x[static_cast<size_t>(i)] = cone[static_cast<size_t>(i)].dir.z();  // chord D cos(theta), D = 1
    w[static_cast<size_t>(i)] = cone[static_cast<size_t>(i)].weight;
  }
  return robust_mean(x.data(), w.data(), k, options.reject_outliers, tmp.data());
}

float mesh_diameter(const Mesh& mesh) {
  std::vector<char> used(static_cast<size_t>(mesh.V.rows()), 0);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int i = mesh.F(f, k);
      if (i >= 0 && i < mesh.V.rows()) used[static_cast<size_t>(i)] = 1;
    }
  std::vector<Vec3> pts;
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i)
    if (used[static_cast<size_t>(i)] && mesh.V.row(i).allFinite()) pts.push_back(mesh.V.row(i).transpose());
  if (pts.size() < 2) return 0.0f;

  // Extreme vertices along 64 directions spread over a hemisphere (Fibonacci lattice): the
  // diameter's endpoints are extreme along its own direction, so some pair of these is close.
  constexpr int kDirs = 64;
  Eigen::Matrix<float, 3, kDirs> dirs;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int d = 0; d < kDirs; ++d) {
    const double z = (d + 0.5) / kDirs, r = std::sqrt(1.0 - z * z), phi = golden * d;
    dirs.col(d) = Vec3(static_cast<float>(r * std::cos(phi)), static_cast<float>(r * std::sin(phi)), static_cast<float>(z));
  }
  std::vector<float> lo(kDirs, std::numeric_limits<float>::infinity()), hi(kDirs, -std::numeric_limits<float>::infinity());
  std::vector<int> ilo(kDirs, 0), ihi(kDirs, 0);
  // Projections in blocks through a matrix product (vectorized), then a scan per direction.
  constexpr int kBlock = 512;
  Eigen::Matrix<float, Eigen::Dynamic, 3> blk(kBlock, 3);
  Eigen::Matrix<float, Eigen::Dynamic, kDirs> proj(kBlock, kDirs);
  for (size_t start = 0; start < pts.size(); start += kBlock) {
    const int cnt = static_cast<int>(std::min<size_t>(kBlock, pts.size() - start));
    for (int r = 0; r < cnt; ++r) blk.row(r) = pts[start + static_cast<size_t>(r)].transpose();
    proj.topRows(cnt).noalias() = blk.topRows(cnt) * dirs;
    for (int d = 0; d < kDirs; ++d) {
      const size_t du = static_cast<size_t>(d);
      const auto col = proj.col(d).head(cnt);
      Eigen::Index at;
      // The index-free reductions vectorize; the index is looked up only on improvement.
      if (col.minCoeff() < lo[du]) lo[du] = col.minCoeff(&at), ilo[du] = static_cast<int>(start) + static_cast<int>(at);
      if (col.maxCoeff() > hi[du]) hi[du] = col.maxCoeff(&at), ihi[du] = static_cast<int>(start) + static_cast<int>(at);
    }
  }
  std::vector<int> cand(ilo);
  cand.insert(cand.end(), ihi.begin(), ihi.end());
  std::sort(cand.begin(), cand.end());
  cand.erase(std::unique(cand.begin(), cand.end()), cand.end());
  int a = cand.front(), b = cand.front();
  float best = 0.0f;
  for (size_t i = 0; i < cand.size(); ++i)
    for (size_t j = i + 1; j < cand.size(); ++j) {
      const float d2 = (pts[static_cast<size_t>(cand[i])] - pts[static_cast<size_t>(cand[j])]).squaredNorm();
      if (d2 > best) best = d2, a = cand[i], b = cand[j];
    }
  // Double-normal refinement: the farthest vertex from one end, alternately, until it stops growing.
  for (int it = 0; it < 6; ++it) {
    const Vec3 pa = pts[static_cast<size_t>(a)];
    int far = b;
    float fd = best;
    for (size_t i = 0; i < pts.size(); ++i) {
      const float d2 = (pts[i] - pa).squaredNorm();
      if (d2 > fd) fd = d2, far = static_cast<int>(i);
    }
    if (far == b) break;
    best = fd;
    b = a;
    a = far;
  }
  return std::sqrt(best);
}

ShapeDiameterResult compute_shape_diameter(const Mesh& mesh, const RayScene& scene, SampleSet& samples,
                                           const ShapeDiameterOptions& options) {
  validate(options);
  const int n = samples.size();
  if (samples.N.rows() != n || static_cast<int>(samples.face.size()) != n)
    throw InputError("samples: " + std::to_string(n) + " positions but " + std::to_string(samples.N.rows()) +
                     " normals and " + std::to_string(samples.face.size()) + " face ids");
  if (scene.num_faces() != mesh.num_faces())
    throw InputError("shape diameter: the ray scene has " + std::to_string(scene.num_faces()) +
                     " faces but the mesh has " + std::to_string(mesh.num_faces()));
  for (int i = 0; i < n; ++i) {
    const int f = samples.face[static_cast<size_t>(i)];
    if (f < -1 || f >= mesh.num_faces())
      throw InputError("samples: sample " + std::to_string(i) + " has face id " + std::to_string(f) +
                       " but the mesh has " + std::to_string(mesh.num_faces()) + " faces");
    if (!samples.P.row(i).allFinite())
      throw InputError("samples: sample " + std::to_string(i) + " has a NaN or infinite position");
  }

  ShapeDiameterResult res;
  res.raw.assign(static_cast<size_t>(n), kNaN);
  res.inward.assign(static_cast<size_t>(n), 0);
  samples.sdf.assign(static_cast<size_t>(n), 0.0f);
  if (n == 0) return res;

  const std::vector<SdfConeRay> cone = shape_diameter_cone(options);
  const int k = options.rays;
  const int m = std::min(options.parity_rays, k);
  const Vec3 blo = scene.bbox_min(), bhi = scene.bbox_max();
  const float diag = mesh.num_faces() > 0 ? (bhi - blo).norm() : 0.0f;
  const float tnear = options.origin_offset * diag;

  // Unit axis of each sample: its stored normal, else its face's normal; zero when neither is
  // usable (such samples are filled from neighbours).
  std::vector<Vec3> axis(static_cast<size_t>(n), Vec3::Zero());
  for (int i = 0; i < n; ++i) {
    Vec3 a = samples.N.row(i).transpose();
    const int f = samples.face[static_cast<size_t>(i)];
    if (!(a.allFinite() && a.norm() > 0.5f) && f >= 0) a = scene.face_normals().row(f).transpose();
    if (a.allFinite() && a.norm() > 0.5f) axis[static_cast<size_t>(i)] = a.normalized();
  }

  // Cone rays rely on tnear alone to skip their own face (it is crossed at t = 0 and every cone
  // ray leaves it at >= 90 - half-angle degrees): no filter callback, which is faster. Very wide
  // cones (near-grazing rays) and the parity rays (which run the filter anyway) also name it.
  const bool cone_ignores_own = options.cone_angle_deg > 150.0f || !(tnear > 0.0f);
  auto make_ray = [&](int i, int side, int j, Ray& r, bool ignore_own) {
    const Vec3 a = side * axis[static_cast<size_t>(i)];
    Vec3 t, b;
    frame(a, t, b);
    const Vec3& d = cone[static_cast<size_t>(j)].dir;
    r.origin = samples.P.row(i).transpose();
    r.dir = d.x() * t + d.y() * b + d.z() * a;  // unit to rounding: orthonormal frame, unit d
    r.tnear = tnear;
    r.tfar = std::numeric_limits<float>::infinity();
    r.ignore_face = ignore_own ? samples.face[static_cast<size_t>(i)] : -1;
  };

  // Measured (3000 samples, one core, min of 5 interleaved runs): tracing samples in Morton
  // order instead of sample order cuts the SDF time by 10-17% on 17-50k-face PSB models
  // (Armadillo/281 74.6 -> 61.6 ms, Cup/21 56.1 -> 49.0 ms, Chair/101 37.6 -> 33.1 ms).
  const std::vector<int> order = morton_order(samples.P, blo, bhi);

  // Pass 1: parity vote per sample. vote +1: inside along +axis; -1: along -axis; 0: tie.
  // Adaptive: one ray per side first; more (up to parity_rays) only when that pair is not a
  // clean odd/even split. Same decisions as always shooting 3 on 76 PSB models, ~10% faster.
  std::vector<signed char> vote(static_cast<size_t>(n), 0);
  for_range(n, options.parallel, 64, [&](int begin, int end) {
    Ray r;
    for (int oi = begin; oi < end; ++oi) {
      const int i = order[static_cast<size_t>(oi)];
      if (axis[static_cast<size_t>(i)].squaredNorm() == 0.0f) continue;
      int odd[2] = {0, 0}, even[2] = {0, 0};  // [0]: +axis side, [1]: -axis side
      for (int j = 0; j < m; ++j) {
        for (int s = 0; s < 2; ++s) {
          make_ray(i, s == 0 ? 1 : -1, j, r, true);
          const RayCrossings c = scene.crossings(r);
          if (c.ambiguous) continue;
          (c.count % 2 ? odd : even)[s] += 1;
        }
        if (j == 0 && std::abs((odd[0] + even[1]) - (odd[1] + even[0])) == 2) break;
      }
      const int margin = (odd[0] + even[1]) - (odd[1] + even[0]);
      vote[static_cast<size_t>(i)] = static_cast<signed char>((margin > 0) - (margin < 0));
    }
  });

  int decided = 0, outward = 0;
  for (signed char v : vote) {
    decided += v != 0;
    outward += v < 0;
  }
  res.orientation_agreement = decided > 0 ? static_cast<float>(outward) / static_cast<float>(decided) : 0.0f;
  FacingFilter facing = FacingFilter::kAny;
  if (options.hit_rule == SdfHitRule::kFirstBackFacing ||
      (options.hit_rule == SdfHitRule::kAuto && decided >= 8 &&
       (res.orientation_agreement >= options.trusted_orientation ||
        res.orientation_agreement <= 1.0f - options.trusted_orientation))) {
    res.orientation_trusted = true;
    // Stored normals outward: a ray leaves the solid through a face's back, dot(dir, n) > 0.
    facing = res.orientation_agreement >= 0.5f ? FacingFilter::kBack : FacingFilter::kFront;
  }

  // Pass 2: the cone on the inside (or on both sides when in doubt).
  std::vector<char> undecided(static_cast<size_t>(n), 0);
  for_range(n, options.parallel, 16, [&](int begin, int end) {
    Scratch sc(k);
    auto shoot = [&](int i, int side) {
      for (int j = 0; j < k; ++j) make_ray(i, side, j, sc.rays[static_cast<size_t>(j)], cone_ignores_own);
      scene.intersect(sc.rays, sc.hits, facing, options.batch_mode);
      int h = 0;
      for (int j = 0; j < k; ++j) {
        const RayHit& hit = sc.hits[static_cast<size_t>(j)];
        if (!hit.hit() || !std::isfinite(hit.t)) continue;
        sc.len[static_cast<size_t>(h)] = hit.t;
        sc.wt[static_cast<size_t>(h)] = cone[static_cast<size_t>(j)].weight;
        ++h;
      }
      ConeResult c;
      c.hits = h;
      c.value = robust_mean(sc.len.data(), sc.wt.data(), h, options.reject_outliers, sc.tmp.data());
      return c;
    };
    // The better of two sides: more hits, then the thinner value (symmetric in the two sides,
    // so the result does not depend on which way the stored normal points).
    auto better = [](const ConeResult& x, const ConeResult& y) {
      if (x.hits != y.hits) return x.hits > y.hits;
      return x.value <= y.value;
    };
    for (int oi = begin; oi < end; ++oi) {
      const int i = order[static_cast<size_t>(oi)];
      if (axis[static_cast<size_t>(i)].squaredNorm() == 0.0f) continue;
      const int v = vote[static_cast<size_t>(i)];
      int side = v;
      ConeResult c;
      if (v != 0) {
        c = shoot(i, v);
        if (c.hits < options.min_hit_fraction * static_cast<float>(k)) {
          const ConeResult o = shoot(i, -v);
          if (o.hits > c.hits) c = o, side = -v;
        }
      } else {
        undecided[static_cast<size_t>(i)] = 1;
        const ConeResult p = shoot(i, 1), q = shoot(i, -1);
        if (better(p, q)) c = p, side = 1;
        else c = q, side = -1;
      }
      if (c.hits > 0) {
        res.raw[static_cast<size_t>(i)] = c.value;
        res.inward[static_cast<size_t>(i)] = static_cast<signed char>(side);
      }
    }
  });

  // Pass 3: fill samples without a value from their nearest valid neighbours.
  std::vector<int> valid_idx;
  for (int i = 0; i < n; ++i) {
    if (std::isfinite(res.raw[static_cast<size_t>(i)])) valid_idx.push_back(i);
    res.undecided += undecided[static_cast<size_t>(i)];
    res.flipped += res.inward[static_cast<size_t>(i)] > 0;
  }
  res.filled = n - static_cast<int>(valid_idx.size());
  if (res.filled > 0) {
    if (valid_idx.empty()) {
      std::fill(res.raw.begin(), res.raw.end(), 0.0f);
    } else {
      MatX3f vp(static_cast<Eigen::Index>(valid_idx.size()), 3);
      for (size_t j = 0; j < valid_idx.size(); ++j) vp.row(static_cast<Eigen::Index>(j)) = samples.P.row(valid_idx[j]);
      const KnnIndex index(vp);
      const int kk = std::min<int>(8, static_cast<int>(valid_idx.size()));
      std::vector<int> idx(static_cast<size_t>(kk));
      std::vector<float> d2(static_cast<size_t>(kk));
      for (int i = 0; i < n; ++i) {
        if (std::isfinite(res.raw[static_cast<size_t>(i)])) continue;
        const Vec3 p = samples.P.row(i).transpose();
        const int got = index.knn(p.data(), kk, idx.data(), d2.data());
        double s = 0.0;
        for (int j = 0; j < got; ++j) s += res.raw[static_cast<size_t>(valid_idx[static_cast<size_t>(idx[static_cast<size_t>(j)])])];
        res.raw[static_cast<size_t>(i)] = got > 0 ? static_cast<float>(s / got) : 0.0f;
      }
    }
  }

  // Optional bilateral smoothing over the nearest samples (spatial sigma: distance to the k-th
  // neighbour; range sigma: smooth_range times the sample's own value).
  if (options.smooth_neighbors > 0 && n > 1) {
    const int kk = std::min(options.smooth_neighbors, n - 1);
    const KnnIndex index(samples.P);
    std::vector<float> d2;
    const std::vector<int> nb = index.knn_self(kk, &d2);
    std::vector<float> out(static_cast<size_t>(n));
    for_range(n, options.parallel, 256, [&](int begin, int end) {
      for (int i = begin; i < end; ++i) {
        const float xi = res.raw[static_cast<size_t>(i)];
        const size_t row = static_cast<size_t>(i) * static_cast<size_t>(kk);
        const float s2 = std::max(d2[row + static_cast<size_t>(kk) - 1], 1e-20f);
        const float r = options.smooth_range * xi;
        const float r2 = std::max(r * r, 1e-20f);
        double sw = 1.0, swx = xi;
        for (int j = 0; j < kk; ++j) {
          const int q = nb[row + static_cast<size_t>(j)];
          if (q < 0) continue;
          const float xq = res.raw[static_cast<size_t>(q)];
          const float w = std::exp(-0.5f * d2[row + static_cast<size_t>(j)] / s2) * std::exp(-0.5f * (xq - xi) * (xq - xi) / r2);
          sw += w;
          swx += static_cast<double>(w) * xq;
        }
        out[static_cast<size_t>(i)] = static_cast<float>(swx / sw);
      }
    });
    res.raw.swap(out);
  }

  // Normalization into samples.sdf.
  if (options.normalization == SdfNormalization::kLogMinMax) {
    const auto [mn, mx] = std::minmax_element(res.raw.begin(), res.raw.end());
    const float lo = *mn, range = *mx - *mn;
    res.normalizer = range;
    const float denom = std::log(options.log_alpha + 1.0f);
    for (int i = 0; i < n; ++i) {
      const float x = range > 0.0f ? (res.raw[static_cast<size_t>(i)] - lo) / range : 0.0f;
      samples.sdf[static_cast<size_t>(i)] = std::clamp(std::log(options.log_alpha * x + 1.0f) / denom, 0.0f, 1.0f);
    }
  } else {
    float norm = options.normalization == SdfNormalization::kDiameter ? mesh_diameter(mesh) : diag;
    if (!(norm > 0.0f)) norm = diag > 0.0f ? diag : 1.0f;
    res.normalizer = norm;
    for (int i = 0; i < n; ++i)
      samples.sdf[static_cast<size_t>(i)] = std::clamp(res.raw[static_cast<size_t>(i)] / norm, 0.0f, 1.0f);
  }

  if (options.orient_normals)
    for (int i = 0; i < n; ++i)
      if (res.inward[static_cast<size_t>(i)] > 0) samples.N.row(i) *= -1.0f;
  return res;
}

ShapeDiameterResult compute_shape_diameter(const Mesh& mesh, SampleSet& samples, const ShapeDiameterOptions& options) {
  validate(options);
  const RayScene scene(mesh);
  return compute_shape_diameter(mesh, scene, samples, options);
}

}  // namespace inspire
