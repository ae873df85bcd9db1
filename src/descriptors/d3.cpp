#include "descriptors/d3.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <numeric>
#include <string>
#include <vector>

#include "core/error.h"

#if defined(__SSE2__)
#include <immintrin.h>
#endif

namespace inspire {

namespace detail {
namespace {

// Structure-of-arrays copy of sample positions (optionally permuted), for SIMD distance loops.
struct SoaPoints {
  int n = 0;
  std::vector<float> x, y, z;
  SoaPoints(const MatX3f& P, const std::vector<int>* order) : n(static_cast<int>(P.rows())) {
    x.resize(static_cast<std::size_t>(n));
    y.resize(static_cast<std::size_t>(n));
    z.resize(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      const int r = order ? (*order)[static_cast<std::size_t>(i)] : i;
      x[static_cast<std::size_t>(i)] = P(r, 0);
      y[static_cast<std::size_t>(i)] = P(r, 1);
      z[static_cast<std::size_t>(i)] = P(r, 2);
    }
  }
};

// Largest squared distance from point i to the points j > i.
float max_dist2_from(const SoaPoints& p, int i) {
  const float xi = p.x[static_cast<std::size_t>(i)], yi = p.y[static_cast<std::size_t>(i)], zi = p.z[static_cast<std::size_t>(i)];
  int j = i + 1;
  float m = 0;
#if defined(__SSE2__)
  __m128 vm = _mm_setzero_ps();
  const __m128 vx = _mm_set1_ps(xi), vy = _mm_set1_ps(yi), vz = _mm_set1_ps(zi);
  for (; j + 4 <= p.n; j += 4) {
    const __m128 dx = _mm_sub_ps(_mm_loadu_ps(p.x.data() + j), vx);
    const __m128 dy = _mm_sub_ps(_mm_loadu_ps(p.y.data() + j), vy);
    const __m128 dz = _mm_sub_ps(_mm_loadu_ps(p.z.data() + j), vz);
    vm = _mm_max_ps(vm, _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz)));
  }
  alignas(16) float lanes[4];
  _mm_store_ps(lanes, vm);
  m = std::max(std::max(lanes[0], lanes[1]), std::max(lanes[2], lanes[3]));
#endif
  for (; j < p.n; ++j) {
    const float dx = p.x[static_cast<std::size_t>(j)] - xi, dy = p.y[static_cast<std::size_t>(j)] - yi,
                dz = p.z[static_cast<std::size_t>(j)] - zi;
    m = std::max(m, dx * dx + dy * dy + dz * dz);
  }
  return m;
}

// Sum of the distances from point i to every point (itself included, at distance 0) and the
// largest squared distance, in a fixed order (deterministic).
void row_stats(const SoaPoints& p, int i, double& sum, float& max2) {
  const float xi = p.x[static_cast<std::size_t>(i)], yi = p.y[static_cast<std::size_t>(i)], zi = p.z[static_cast<std::size_t>(i)];
  int j = 0;
  double total = 0;
  float m = 0;
#if defined(__SSE2__)
  __m128 vm = _mm_setzero_ps();
  const __m128 vx = _mm_set1_ps(xi), vy = _mm_set1_ps(yi), vz = _mm_set1_ps(zi);
  alignas(16) float lanes[4];
  while (j + 4 <= p.n) {
    const int end = std::min(p.n, j + 4096) / 4 * 4;  // float lanes over at most 1024 values each
    __m128 vs = _mm_setzero_ps();
    for (; j < end; j += 4) {
      const __m128 dx = _mm_sub_ps(_mm_loadu_ps(p.x.data() + j), vx);
      const __m128 dy = _mm_sub_ps(_mm_loadu_ps(p.y.data() + j), vy);
      const __m128 dz = _mm_sub_ps(_mm_loadu_ps(p.z.data() + j), vz);
      const __m128 d2 = _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz));
      vm = _mm_max_ps(vm, d2);
      vs = _mm_add_ps(vs, _mm_sqrt_ps(d2));
    }
    _mm_store_ps(lanes, vs);
    total += (static_cast<double>(lanes[0]) + lanes[1]) + (static_cast<double>(lanes[2]) + lanes[3]);
  }
  _mm_store_ps(lanes, vm);
  m = std::max(std::max(lanes[0], lanes[1]), std::max(lanes[2], lanes[3]));
#endif
  for (; j < p.n; ++j) {
    const float dx = p.x[static_cast<std::size_t>(j)] - xi, dy = p.y[static_cast<std::size_t>(j)] - yi,
                dz = p.z[static_cast<std::size_t>(j)] - zi;
    const float d2 = dx * dx + dy * dy + dz * dz;
    m = std::max(m, d2);
    total += std::sqrt(d2);
  }
  sum = total;
  max2 = m;
}

// Cell of the pair (i, j): min(floor(dist * inv_q), qmax) (+ kq[j] when kq is given).
inline int pair_bin(const SoaPoints& p, int i, int j, float inv_q, int qmax, const int* kq) {
  const float dx = p.x[static_cast<std::size_t>(j)] - p.x[static_cast<std::size_t>(i)];
  const float dy = p.y[static_cast<std::size_t>(j)] - p.y[static_cast<std::size_t>(i)];
  const float dz = p.z[static_cast<std::size_t>(j)] - p.z[static_cast<std::size_t>(i)];
  const float f = std::min(std::sqrt(dx * dx + dy * dy + dz * dz) * inv_q, static_cast<float>(qmax));
  return static_cast<int>(f) + (kq ? kq[j] : 0);
}

// pair_bin for every j in (i, n) into idx[0 .. n-i-1); returns n - i - 1.
int pair_bins_from(const SoaPoints& p, int i, float inv_q, int qmax, const int* kq, int* idx) {
  int j = i + 1, t = 0;
#if defined(__SSE2__)
  const __m128 vx = _mm_set1_ps(p.x[static_cast<std::size_t>(i)]), vy = _mm_set1_ps(p.y[static_cast<std::size_t>(i)]),
               vz = _mm_set1_ps(p.z[static_cast<std::size_t>(i)]);
  const __m128 vinv = _mm_set1_ps(inv_q), vmax = _mm_set1_ps(static_cast<float>(qmax));
  for (; j + 4 <= p.n; j += 4, t += 4) {
    const __m128 dx = _mm_sub_ps(_mm_loadu_ps(p.x.data() + j), vx);
    const __m128 dy = _mm_sub_ps(_mm_loadu_ps(p.y.data() + j), vy);
    const __m128 dz = _mm_sub_ps(_mm_loadu_ps(p.z.data() + j), vz);
    const __m128 d = _mm_sqrt_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz)));
    __m128i q = _mm_cvttps_epi32(_mm_min_ps(_mm_mul_ps(d, vinv), vmax));
    if (kq) q = _mm_add_epi32(q, _mm_loadu_si128(reinterpret_cast<const __m128i*>(kq + j)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(idx + t), q);
  }
#endif
  for (; j < p.n; ++j, ++t) idx[t] = pair_bin(p, i, j, inv_q, qmax, kq);
  return t;
}

// Pair subsampling: row i keeps the pairs (i, j > i) at j = i + 1 + floor(phase + k / keep),
// k = 0, 1, ..., with the phase drawn uniformly in [0, 1 / keep) from a SplitMix64 hash of
// (seed, i). Every pair is kept with probability exactly `keep` (systematic sampling with a
// random start per row: cheaper than per-pair Bernoulli draws, and stratified over j), and the
// kept pairs do not depend on threads or scheduling.
class RowStride {
 public:
  RowStride(std::uint64_t seed, int i, double keep) : stride_(1.0 / keep) {
    std::uint64_t z = seed ^ (0x9E3779B97F4A7C15ull * static_cast<std::uint64_t>(i + 1));
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    t_ = static_cast<double>(z >> 11) * 0x1.0p-53 * stride_;
  }
  // Offset (>= 0) past i + 1 of the next kept pair.
  long long next() {
    const long long j = static_cast<long long>(t_);
    t_ += stride_;
    return j;
  }

 private:
  double stride_, t_;
};

}  // namespace
}  // namespace detail

std::vector<std::uint64_t> pair_distance_counts(const MatX3f& P, float max_distance, int cells,
                                                std::int64_t max_pairs, std::uint64_t seed, bool parallel,
                                                std::int64_t* pairs) {
  const int n = static_cast<int>(P.rows());
  if (cells < 1) throw InputError("pair distances: need at least one cell");
  if (!(max_distance > 0) || !std::isfinite(max_distance)) throw InputError("pair distances: bad max distance");
  if (!P.allFinite()) throw InputError("pair distances: sample positions contain NaN or infinity");
  if (max_pairs < 0) throw InputError("pair distances: max_pairs must be >= 0");
  std::vector<std::uint64_t> counts(static_cast<std::size_t>(cells), 0);
  if (pairs) *pairs = 0;
  if (n < 2) return counts;
  const detail::SoaPoints pts(P, nullptr);
  const double all_pairs = 0.5 * static_cast<double>(n) * (n - 1);
  const bool subsample = max_pairs > 0 && static_cast<double>(max_pairs) < all_pairs;
  const double keep = subsample ? static_cast<double>(max_pairs) / all_pairs : 1.0;
  const float inv_q = static_cast<float>(cells / static_cast<double>(max_distance));
  std::mutex lock;
  std::int64_t total = 0;
  auto body = [&](const tbb::blocked_range<int>& range) {
    std::vector<std::uint64_t> local(static_cast<std::size_t>(cells), 0);
    std::vector<int> idx(static_cast<std::size_t>(n));
    std::int64_t taken = 0;
    for (int i = range.begin(); i != range.end(); ++i) {
      if (!subsample) {
        const int m = detail::pair_bins_from(pts, i, inv_q, cells - 1, nullptr, idx.data());
        for (int t = 0; t < m; ++t) ++local[static_cast<std::size_t>(idx[static_cast<std::size_t>(t)])];
        taken += m;
      } else {
        detail::RowStride stride(seed, i, keep);
        for (long long j = i + 1 + stride.next(); j < n; j = i + 1 + stride.next()) {
          ++local[static_cast<std::size_t>(detail::pair_bin(pts, i, static_cast<int>(j), inv_q, cells - 1, nullptr))];
          ++taken;
        }
      }
    }
    std::lock_guard<std::mutex> g(lock);
    for (std::size_t c = 0; c < local.size(); ++c) counts[c] += local[c];
    total += taken;
  };
  if (parallel) tbb::parallel_for(tbb::blocked_range<int>(0, n, 32), body);
  else body(tbb::blocked_range<int>(0, n));
  if (pairs) *pairs = total;
  return counts;
}

float pair_distance_scale(const MatX3f& P, DistanceNormalization normalization, float fixed) {
  float s = 1.0f;
  switch (normalization) {
    case DistanceNormalization::kUnitCubeDiagonal:
      s = std::sqrt(3.0f);
      break;
    case DistanceNormalization::kFixed:
      if (!std::isfinite(fixed) || !(fixed > 0))
        throw InputError("pair distances: fixed_max_distance must be a positive number");
      s = fixed;
      break;
    case DistanceNormalization::kBoundingBoxDiagonal:
      if (P.rows() > 0) s = (P.colwise().maxCoeff() - P.colwise().minCoeff()).norm();
      break;
    case DistanceNormalization::kMaxPairwise: {
      const detail::SoaPoints pts(P, nullptr);
      float m2 = 0;
      for (int i = 0; i + 1 < pts.n; ++i) m2 = std::max(m2, detail::max_dist2_from(pts, i));
      s = std::sqrt(m2);
      break;
    }
  }
  return (std::isfinite(s) && s > 0) ? s : 1.0f;
}

std::vector<D3Channel> default_d3_channels() {
  return {{D3Descriptor::kSdf, 1.0f, -1.0f}, {D3Descriptor::kSdfLogRange, 1.0f, 0.0f}, {D3Descriptor::kCentrality, 1.0f, 0.0f}};
}

D3Options d3_paper_options() {
  D3Options o;
  o.bins = 32;
  o.own_bin_mass = 0.5f;
  o.channels = {{D3Descriptor::kSdf, 1.0f, 0.0f}};
  o.distance_normalization = DistanceNormalization::kUnitCubeDiagonal;
  return o;
}

namespace {

constexpr int kMaxChannels = 8;

void validate(const SampleSet& samples, const D3Options& o) {
  const int n = samples.size();
  if (n < 2) throw InputError("D3: need at least 2 samples, got " + std::to_string(n));
  if (static_cast<int>(samples.sdf.size()) != n)
    throw InputError("D3: samples have " + std::to_string(samples.sdf.size()) + " SDF values for " +
                     std::to_string(n) + " points (run shape_diameter first)");
  if (!samples.P.allFinite()) throw InputError("D3: sample positions contain NaN or infinity");
  for (float v : samples.sdf)
    if (!std::isfinite(v)) throw InputError("D3: SDF values contain NaN or infinity");
  if (o.bins < 2 || o.bins > 128 || (o.bins & (o.bins - 1)) != 0)
    throw InputError("D3: bins must be a power of two in [2, 128], got " + std::to_string(o.bins));
  if (o.splat_radius < 0 || o.splat_radius > 4) throw InputError("D3: splat_radius must be in [0, 4]");
  if (o.sdf_subbins < 1 || o.sdf_subbins > 16) throw InputError("D3: sdf_subbins must be in [1, 16]");
  if (o.distance_subbins < 1 || o.distance_subbins > 64) throw InputError("D3: distance_subbins must be in [1, 64]");
  if (!(o.sigma_bins > 0) && !(o.own_bin_mass > 0 && o.own_bin_mass < 1))
    throw InputError("D3: own_bin_mass must be in (0, 1)");
  if (!std::isfinite(o.sigma_bins)) throw InputError("D3: sigma_bins must be finite");
  if (o.max_pairs < 0) throw InputError("D3: max_pairs must be >= 0");
  if (o.max_pairs == 0 && n > 90000)
    throw InputError("D3: " + std::to_string(n) + " samples are too many for all pairs; set max_pairs");
  if (o.channels.empty() || static_cast<int>(o.channels.size()) > kMaxChannels)
    throw InputError("D3: need 1 to " + std::to_string(kMaxChannels) + " channels, got " + std::to_string(o.channels.size()));
  for (const D3Channel& c : o.channels) {
    if (c.descriptor != D3Descriptor::kSdf && c.descriptor != D3Descriptor::kSdfLogRange &&
        c.descriptor != D3Descriptor::kCentrality)
      throw InputError("D3: unknown channel descriptor");
    if (!std::isfinite(c.weight) || !(c.weight > 0)) throw InputError("D3: channel weights must be positive numbers");
    if (!std::isfinite(c.pair_weight_exponent) || std::abs(c.pair_weight_exponent) > 4)
      throw InputError("D3: pair_weight_exponent must be in [-4, 4]");
  }
  if (!(o.pair_weight_floor > 0 && o.pair_weight_floor <= 1)) throw InputError("D3: pair_weight_floor must be in (0, 1]");
  if (!std::isfinite(o.log_alpha) || !(o.log_alpha > 0)) throw InputError("D3: log_alpha must be a positive number");
  if (!(o.log_range_percentile >= 0 && o.log_range_percentile < 0.5f))
    throw InputError("D3: log_range_percentile must be in [0, 0.5)");
  if (!std::isfinite(o.centrality_scale) || !(o.centrality_scale > 0))
    throw InputError("D3: centrality_scale must be a positive number");
}

bool uses(const D3Options& o, D3Descriptor d) {
  return std::any_of(o.channels.begin(), o.channels.end(), [d](const D3Channel& c) { return c.descriptor == d; });
}

// Per sample: sum of distances to all samples; and the largest pair distance.
struct RowStats {
  std::vector<double> sum;
  float max_distance = 0;
};

RowStats row_stats(const MatX3f& P, bool parallel) {
  const detail::SoaPoints pts(P, nullptr);
  const int n = pts.n;
  RowStats r;
  r.sum.assign(static_cast<std::size_t>(n), 0.0);
  std::vector<float> m2(static_cast<std::size_t>(n), 0.0f);
  auto body = [&](const tbb::blocked_range<int>& range) {
    for (int i = range.begin(); i != range.end(); ++i)
      detail::row_stats(pts, i, r.sum[static_cast<std::size_t>(i)], m2[static_cast<std::size_t>(i)]);
  };
  if (parallel) tbb::parallel_for(tbb::blocked_range<int>(0, n, 64), body);
  else body(tbb::blocked_range<int>(0, n));
  r.max_distance = std::sqrt(*std::max_element(m2.begin(), m2.end()));
  return r;
}

// Linear-interpolated quantile q of sorted values.
float quantile_sorted(const std::vector<float>& v, double q) {
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double t = pos - static_cast<double>(i);
  if (i + 1 >= v.size()) return v.back();
  return static_cast<float>(v[i] * (1 - t) + v[i + 1] * t);
}

std::vector<float> descriptor_values(const SampleSet& samples, D3Descriptor d, const D3Options& o, const RowStats* stats) {
  const int n = samples.size();
  std::vector<float> x(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) x[static_cast<std::size_t>(i)] = std::clamp(samples.sdf[static_cast<std::size_t>(i)], 0.0f, 1.0f);
  switch (d) {
    case D3Descriptor::kSdf:
      break;
    case D3Descriptor::kSdfLogRange: {
      std::vector<float> sorted = x;
      std::sort(sorted.begin(), sorted.end());
      const float lo = quantile_sorted(sorted, o.log_range_percentile);
      const float hi = quantile_sorted(sorted, 1.0 - o.log_range_percentile);
      const double range = static_cast<double>(hi) - lo;
      const double denom = std::log(static_cast<double>(o.log_alpha) + 1.0);
      for (float& v : x) {
        const double t = range > 1e-12 ? std::clamp((v - lo) / range, 0.0, 1.0) : 0.0;
        v = static_cast<float>(std::clamp(std::log(o.log_alpha * t + 1.0) / denom, 0.0, 1.0));
      }
      break;
    }
    case D3Descriptor::kCentrality: {
      RowStats own;
      if (!stats) {
        own = row_stats(samples.P, false);
        stats = &own;
      }
      double mean = 0;
      for (double s : stats->sum) mean += s;
      mean /= static_cast<double>(n);
      for (int i = 0; i < n; ++i)
        x[static_cast<std::size_t>(i)] =
            mean > 0 ? static_cast<float>(std::min(1.0, o.centrality_scale * stats->sum[static_cast<std::size_t>(i)] / mean)) : 0.0f;
      break;
    }
  }
  return x;
}

// splat[k * (2R+1) + t] for sub-bin k of an axis with `bins` bins and `sub` sub-bins per bin.
struct SplatTable {
  int width = 0;
  std::vector<int> first;
  std::vector<double> w;
  SplatTable(int bins, int sub, double sigma, int radius) : width(2 * radius + 1) {
    const int k_count = bins * sub;
    first.resize(static_cast<std::size_t>(k_count));
    w.resize(static_cast<std::size_t>(k_count * width));
    for (int k = 0; k < k_count; ++k)
      first[static_cast<std::size_t>(k)] =
          gaussian_splat((k + 0.5) / sub, sigma, radius, bins, w.data() + static_cast<std::size_t>(k) * width);
  }
};

// One channel: the folded level 0 (stored layout, unnormalized) of the values x (N, in [0, 1])
// on both descriptor axes, pair distances divided by max_distance, each pair weighted by
// (max(x_i, floor) max(x_j, floor))^exponent at the counting sub-bin centres.
std::vector<double> channel_level0(const MatX3f& P, const std::vector<float>& x, const D3Options& o, float max_distance,
                                   float exponent, std::int64_t* pairs_out) {
  const int n = static_cast<int>(P.rows());
  const int B = o.bins, K = B * o.sdf_subbins, Q = B * o.distance_subbins;
  const double sigma = o.sigma_bins > 0 ? o.sigma_bins : gaussian_sigma_for_own_bin_mass(o.own_bin_mass);

  // Samples sorted by sub-bin, so that for i < j (sorted) k_i <= k_j: counts land in the
  // upper triangle only and each i touches one slice of the counting grid.
  std::vector<int> ks(static_cast<std::size_t>(n)), order(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i)
    ks[static_cast<std::size_t>(i)] = std::clamp(static_cast<int>(std::floor(x[static_cast<std::size_t>(i)] * K)), 0, K - 1);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return ks[static_cast<std::size_t>(a)] < ks[static_cast<std::size_t>(b)]; });
  const detail::SoaPoints pts(P, &order);
  // The sub-bins that occur, and each sorted sample's index among them (its row in the
  // counting grid, which only has rows for occurring sub-bins).
  std::vector<int> used;
  std::vector<int> usorted(static_cast<std::size_t>(n)), kq(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const int k = ks[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])];
    if (used.empty() || used.back() != k) used.push_back(k);
    usorted[static_cast<std::size_t>(i)] = static_cast<int>(used.size()) - 1;
    kq[static_cast<std::size_t>(i)] = usorted[static_cast<std::size_t>(i)] * Q;  // row offset in a slice
  }
  const int U = static_cast<int>(used.size());
  const int u_last = U - 1;
  if (static_cast<double>(U) * U * Q > double(1 << 26))
    throw InputError("D3: counting grid of " + std::to_string(U) + "^2 x " + std::to_string(Q) +
                     " cells is too large; lower sdf_subbins or distance_subbins");

  const double all_pairs = 0.5 * static_cast<double>(n) * (n - 1);
  const bool subsample = o.max_pairs > 0 && static_cast<double>(o.max_pairs) < all_pairs;
  const double keep = subsample ? static_cast<double>(o.max_pairs) / all_pairs : 1.0;
  const float inv_q = static_cast<float>(Q / static_cast<double>(max_distance));

  // Counting grid C[u_i][u_j][q], u_i <= u_j. Each task counts into a private slice for its
  // current u_i and adds it into the grid under that slice's lock when u_i changes.
  const std::size_t slice = static_cast<std::size_t>(U) * static_cast<std::size_t>(Q);
  std::vector<std::uint32_t> grid(static_cast<std::size_t>(U) * slice, 0);
  std::vector<std::mutex> locks(static_cast<std::size_t>(U));
  std::vector<std::uint64_t> taken_per_i(static_cast<std::size_t>(n), 0);

  auto body = [&](const tbb::blocked_range<int>& range) {
    std::vector<std::uint32_t> local(slice, 0);
    std::vector<int> idx(static_cast<std::size_t>(n));
    int cur = -1;
    auto flush = [&]() {
      if (cur < 0) return;
      const std::size_t lo = static_cast<std::size_t>(cur) * Q, hi = static_cast<std::size_t>(u_last + 1) * Q;
      std::lock_guard<std::mutex> g(locks[static_cast<std::size_t>(cur)]);
      std::uint32_t* dst = grid.data() + static_cast<std::size_t>(cur) * slice;
      for (std::size_t c = lo; c < hi; ++c) dst[c] += local[c];
      std::fill(local.begin() + static_cast<std::ptrdiff_t>(lo), local.begin() + static_cast<std::ptrdiff_t>(hi), 0u);
    };
    for (int i = range.begin(); i != range.end(); ++i) {
      if (usorted[static_cast<std::size_t>(i)] != cur) {
        flush();
        cur = usorted[static_cast<std::size_t>(i)];
      }
      std::uint32_t* cnt = local.data();
      if (!subsample) {
        const int m = detail::pair_bins_from(pts, i, inv_q, Q - 1, kq.data(), idx.data());
        for (int t = 0; t < m; ++t) ++cnt[idx[static_cast<std::size_t>(t)]];
        taken_per_i[static_cast<std::size_t>(i)] = static_cast<std::uint64_t>(m);
      } else {
        // Each pair kept with probability `keep`, seeded per sorted row: deterministic.
        detail::RowStride stride(o.seed, i, keep);
        std::uint64_t taken = 0;
        for (long long j = i + 1 + stride.next(); j < n; j = i + 1 + stride.next()) {
          ++cnt[detail::pair_bin(pts, i, static_cast<int>(j), inv_q, Q - 1, kq.data())];
          ++taken;
        }
        taken_per_i[static_cast<std::size_t>(i)] = taken;
      }
    }
    flush();
  };
  if (o.parallel) tbb::parallel_for(tbb::blocked_range<int>(0, n, 16), body);
  else body(tbb::blocked_range<int>(0, n));
  std::int64_t pairs = 0;
  for (std::uint64_t t : taken_per_i) pairs += static_cast<std::int64_t>(t);
  if (pairs == 0) throw InputError("D3: no sample pairs were kept; raise max_pairs");
  if (pairs_out) *pairs_out = pairs;

  // Pair weights per occurring sub-bin (1 for plain counts).
  std::vector<double> pw(used.size(), 1.0);
  if (exponent != 0)
    for (std::size_t u = 0; u < used.size(); ++u)
      pw[u] = std::pow(std::max((used[u] + 0.5) / K, static_cast<double>(o.pair_weight_floor)), static_cast<double>(exponent));

  // Gaussian bleeding applied to the counts, separably: distance axis, then the two SDF axes.
  const SplatTable sd(B, o.distance_subbins, sigma, o.splat_radius);
  const SplatTable ss(B, o.sdf_subbins, sigma, o.splat_radius);
  const int W = sd.width;
  const std::size_t u = used.size(), Bs = static_cast<std::size_t>(B);
  // D[ui][uj][d], ui <= uj: distance-splatted (weighted) counts.
  std::vector<double> D(u * u * Bs, 0.0);
  for (std::size_t ui = 0; ui < u; ++ui)
    for (std::size_t uj = ui; uj < u; ++uj) {
      const std::uint32_t* c = grid.data() + ui * slice + uj * static_cast<std::size_t>(Q);
      double* dst = D.data() + (ui * u + uj) * Bs;
      const double pair_w = pw[ui] * pw[uj];
      for (int q = 0; q < Q; ++q) {
        if (c[q] == 0) continue;
        const double v = c[q] * pair_w;
        const int f = sd.first[static_cast<std::size_t>(q)];
        const double* w = sd.w.data() + static_cast<std::size_t>(q) * W;
        for (int t = 0; t < W; ++t)
          if (w[t] != 0) dst[f + t] += v * w[t];
      }
    }
  // E[ui][b][d] = sum_uj splat_b(k_uj) D[ui][uj][d].
  std::vector<double> E(u * Bs * Bs, 0.0);
  for (std::size_t ui = 0; ui < u; ++ui)
    for (std::size_t uj = ui; uj < u; ++uj) {
      const double* src = D.data() + (ui * u + uj) * Bs;
      const int f = ss.first[static_cast<std::size_t>(used[uj])];
      const double* w = ss.w.data() + static_cast<std::size_t>(used[uj]) * W;
      for (int t = 0; t < W; ++t) {
        if (w[t] == 0) continue;
        double* dst = E.data() + (ui * Bs + static_cast<std::size_t>(f + t)) * Bs;
        for (std::size_t d = 0; d < Bs; ++d) dst[d] += w[t] * src[d];
      }
    }
  // H[a][b][d] = sum_ui splat_a(k_ui) E[ui][b][d].
  std::vector<double> H(Bs * Bs * Bs, 0.0);
  for (std::size_t ui = 0; ui < u; ++ui) {
    const int f = ss.first[static_cast<std::size_t>(used[ui])];
    const double* w = ss.w.data() + static_cast<std::size_t>(used[ui]) * W;
    for (int t = 0; t < W; ++t) {
      if (w[t] == 0) continue;
      double* dst = H.data() + static_cast<std::size_t>(f + t) * Bs * Bs;
      const double* src = E.data() + ui * Bs * Bs;
      for (std::size_t c = 0; c < Bs * Bs; ++c) dst[c] += w[t] * src[c];
    }
  }
  // Both orders of every pair, folded: row (a < b) holds H[a][b] + H[b][a], row (a, a) H[a][a]
  // (the common factor 2 disappears in the normalization).
  std::vector<double> level0(histogram_level_size(HistogramLayout::kSymmetricCube, B));
  for (int a = 0; a < B; ++a)
    for (int b = a; b < B; ++b) {
      double* row = level0.data() + static_cast<std::size_t>(symmetric_row_index(a, b, B)) * Bs;
      const double* hab = H.data() + (static_cast<std::size_t>(a) * Bs + static_cast<std::size_t>(b)) * Bs;
      const double* hba = H.data() + (static_cast<std::size_t>(b) * Bs + static_cast<std::size_t>(a)) * Bs;
      for (std::size_t d = 0; d < Bs; ++d) row[d] = a == b ? hab[d] : hab[d] + hba[d];
    }
  return level0;
}

}  // namespace

std::vector<float> d3_descriptor_values(const SampleSet& samples, D3Descriptor descriptor, const D3Options& options) {
  validate(samples, options);
  return descriptor_values(samples, descriptor, options, nullptr);
}

D3Result compute_d3(const SampleSet& samples, const D3Options& o) {
  validate(samples, o);
  D3Result result;
  // One O(N^2) pass gives the centrality sums and, on the way, the largest pair distance.
  RowStats stats;
  const bool centrality = uses(o, D3Descriptor::kCentrality);
  if (centrality) stats = row_stats(samples.P, o.parallel);
  if (centrality && o.distance_normalization == DistanceNormalization::kMaxPairwise)
    result.max_distance = (std::isfinite(stats.max_distance) && stats.max_distance > 0) ? stats.max_distance : 1.0f;
  else
    result.max_distance = pair_distance_scale(samples.P, o.distance_normalization, o.fixed_max_distance);

  double weight_sum = 0;
  for (const D3Channel& c : o.channels) weight_sum += c.weight;
  const std::size_t level_size = histogram_level_size(HistogramLayout::kSymmetricCube, o.bins);
  std::vector<float> level0(o.channels.size() * level_size, 0.0f);
  for (std::size_t c = 0; c < o.channels.size(); ++c) {
    const D3Channel& ch = o.channels[c];
    const std::vector<float> x = descriptor_values(samples, ch.descriptor, o, centrality ? &stats : nullptr);
    std::int64_t pairs = 0;
    const std::vector<double> h = channel_level0(samples.P, x, o, result.max_distance, ch.pair_weight_exponent, &pairs);
    if (c == 0) result.pairs = pairs;
    double total = 0;
    for (double v : h) total += v;
    if (!(total > 0)) throw InputError("D3: a channel has no mass");
    const double scale = ch.weight / weight_sum / total;
    float* dst = level0.data() + c * level_size;
    for (std::size_t k = 0; k < level_size; ++k) dst[k] = static_cast<float>(h[k] * scale);
  }
  result.pyramid = make_pyramid(HistogramLayout::kSymmetricCube, o.bins, std::move(level0), static_cast<int>(o.channels.size()));
  return result;
}

Signature d3_signature(const SampleSet& samples, const D3Options& options, const QuantizeOptions& quantize) {
  return Signature::quantize(compute_d3(samples, options).pyramid, quantize);
}

}  // namespace inspire
