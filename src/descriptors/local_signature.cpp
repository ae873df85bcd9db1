#include "descriptors/local_signature.h"

#include <immintrin.h>

#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <new>
#include <numeric>
#include <string>

#include "core/cpu_features.h"
#include "core/error.h"
#include "core/fnv1a.h"
#include "core/parallel_blocks.h"

namespace inspire {

namespace {

bool is_pow2(int v) { return v > 0 && (v & (v - 1)) == 0; }

// Levels of a rows x cols pyramid, finest first, excluding the final 1 x 1 level.
std::vector<std::pair<int, int>> pyramid_dims(int rows, int cols) {
  std::vector<std::pair<int, int>> d;
  while (rows * cols > 1) {
    d.emplace_back(rows, cols);
    rows = std::max(1, rows / 2);
    cols = std::max(1, cols / 2);
  }
  return d;
}

// Sums 2 x 2 blocks (an axis of size 1 stays 1) of a rows x cols integer histogram.
template <class In, class Out>
void coarsen(const In* src, int rows, int cols, Out* dst) {
  const int r2 = std::max(1, rows / 2), c2 = std::max(1, cols / 2);
  const int fr = rows / r2, fc = cols / c2;  // 1 or 2
  if (fr == 2 && fc == 2) {  // the usual level of a square pyramid, without the inner loops
    for (int r = 0; r < r2; ++r) {
      const In* a = src + static_cast<std::size_t>(2 * r) * cols;
      const In* b = a + cols;
      Out* d = dst + static_cast<std::size_t>(r) * c2;
      for (int c = 0; c < c2; ++c)
        d[c] = static_cast<Out>(static_cast<std::uint32_t>(a[2 * c]) + a[2 * c + 1] + b[2 * c] + b[2 * c + 1]);
    }
    return;
  }
  for (int r = 0; r < r2; ++r)
    for (int c = 0; c < c2; ++c) {
      std::uint32_t s = 0;
      for (int a = 0; a < fr; ++a)
        for (int b = 0; b < fc; ++b) s += src[(r * fr + a) * cols + c * fc + b];
      dst[r * c2 + c] = static_cast<Out>(s);
    }
}

// Quantizes a float histogram (positive mass) to integer counts summing exactly to `total`
// (largest-remainder rounding over the non-zero bins).
void quantize_exact(const float* v, int n, int total, std::uint16_t* out, std::vector<float>& frac_buf,
                    std::vector<int>& idx_buf) {
  idx_buf.clear();
  double mass = 0;
  for (int i = 0; i < n; ++i) {
    out[i] = 0;
    if (v[i] > 0) {
      idx_buf.push_back(i);
      mass += v[i];
    }
  }
  const float s = static_cast<float>(total / mass);
  frac_buf.resize(static_cast<size_t>(n));
  int sum = 0;
  for (int i : idx_buf) {
    const float x = v[i] * s;
    const int f = std::min(static_cast<int>(x), total);  // x >= 0: truncation is floor
    out[i] = static_cast<std::uint16_t>(f);
    sum += f;
    frac_buf[static_cast<size_t>(i)] = x - static_cast<float>(f);
  }
  const int rem = std::min(total - sum, static_cast<int>(idx_buf.size()));  // float rounding can leave rem
  if (rem <= 0) {                                                          // slightly off; fix below
    for (size_t k = 0; sum > total && k < idx_buf.size(); ++k) {
      const int i = idx_buf[k];
      const int d = std::min<int>(out[i], sum - total);
      out[i] = static_cast<std::uint16_t>(out[i] - d);
      sum -= d;
    }
    return;
  }
  // The rem largest remainders, ties to the lower bin: one integer key per bin (the bits of a
  // non-negative float order as the float does), selected without the indirect comparator
  // (2.5x faster; the same counts).
  thread_local std::vector<std::uint64_t> keys;
  keys.resize(idx_buf.size());
  for (size_t k = 0; k < idx_buf.size(); ++k) {
    const int i = idx_buf[k];
    keys[k] = (static_cast<std::uint64_t>(std::bit_cast<std::uint32_t>(frac_buf[static_cast<size_t>(i)])) << 32) |
              (0xFFFFFFFFu - static_cast<std::uint32_t>(i));
  }
  std::nth_element(keys.begin(), keys.begin() + (rem - 1), keys.end(), std::greater<>());
  for (size_t k = 0; k < keys.size(); ++k) idx_buf[k] = static_cast<int>(0xFFFFFFFFu - static_cast<std::uint32_t>(keys[k]));
  for (int k = 0; k < rem; ++k) ++out[idx_buf[static_cast<size_t>(k)]];
  sum += rem;
  for (size_t k = 0; sum < total; k = (k + 1) % idx_buf.size()) {  // only after float round-off
    ++out[idx_buf[k]];
    ++sum;
  }
}

void check_options(const LocalSignatureOptions& o) {
  auto bad = [](const std::string& m) { throw InputError("local signature options: " + m); };
  if (!is_pow2(o.spin_bins) || o.spin_bins < 2 || o.spin_bins > 256) bad("spin_bins must be a power of two in [2, 256]");
  if (!is_pow2(o.sdf_bins) || o.sdf_bins < 2 || o.sdf_bins > 256) bad("sdf_bins must be a power of two in [2, 256]");
  if (!is_pow2(o.dist_bins) || o.dist_bins < 2 || o.dist_bins > 256) bad("dist_bins must be a power of two in [2, 256]");
  if (!(o.spin_extent > 0) || !std::isfinite(o.spin_extent)) bad("spin_extent must be positive");
  if (!(o.radius > 0) || !std::isfinite(o.radius)) bad("radius must be positive");
  if (!(o.sdf_max > 0) || !std::isfinite(o.sdf_max)) bad("sdf_max must be positive");
  if (!(o.attenuation > 0) || !(o.attenuation <= 1)) bad("attenuation must be in (0, 1]");
  if (o.threads < 0) bad("threads must be >= 0");
}

LocalSignatures::Layout layout_of(const LocalSignatureOptions& o) {
  return {o.spin_bins, o.sdf_bins, o.dist_bins, o.spin_extent, o.radius, o.sdf_max, o.attenuation};
}

void check_samples(const SampleSet& s, bool need_sdf) {
  const int n = s.size();
  if (s.N.rows() != n) throw InputError("samples: " + std::to_string(n) + " positions but " + std::to_string(s.N.rows()) + " normals");
  if (need_sdf && static_cast<int>(s.sdf.size()) != n)
    throw InputError("samples: local signatures need the SDF of every sample (" + std::to_string(n) +
                     " samples, " + std::to_string(s.sdf.size()) + " SDF values); run the shape diameter step first");
  if (!s.P.allFinite() || !s.N.allFinite()) throw InputError("samples: a position or normal is not finite");
  if (need_sdf)
    for (float v : s.sdf)
      if (!std::isfinite(v)) throw InputError("samples: an SDF value is not finite");
}

// ---------------------------------------------------------------------------------------------
// Orientation evidence gathered during the pair pass.

struct OrientationParams {
  float c = 0;       // cylinder radius around the normal line; also the minimum |beta| of a hit
  float c2 = 0;
  float near2 = 0;   // squared radius of the neighbourhood used for propagation
  Vec3 centroid = Vec3::Zero();
};

// Median nearest-neighbour distance over a deterministic subset of at most 256 samples.
float median_spacing(const MatX3f& P) {
  const int n = static_cast<int>(P.rows());
  if (n < 2) return 0.01f;
  const int m = std::min(n, 256);
  std::vector<float> d(static_cast<size_t>(m));
  for (int k = 0; k < m; ++k) {
    const int i = static_cast<int>(static_cast<long long>(k) * n / m);
    float best = std::numeric_limits<float>::infinity();
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      const float d2 = (P.row(j) - P.row(i)).squaredNorm();
      if (d2 > 0) best = std::min(best, d2);
    }
    d[static_cast<size_t>(k)] = std::isfinite(best) ? std::sqrt(best) : 0.01f;
  }
  std::nth_element(d.begin(), d.begin() + m / 2, d.end());
  return std::max(d[static_cast<size_t>(m / 2)], 1e-4f);
}

OrientationParams orientation_params(const SampleSet& s) {
  OrientationParams o;
  const float m = median_spacing(s.P);
  // 2.5 median spacings: about 4 samples fall in the cylinder where a sheet crosses it
  // perpendicularly (Poisson: a crossing is missed about 1% of the time).
  o.c = 2.5f * m;
  o.c2 = o.c * o.c;
  o.near2 = 4.0f * o.c2;
  if (s.size() > 0) o.centroid = s.P.colwise().mean().transpose();
  return o;
}

struct Vote {
  std::int8_t sign = 1;  // raw outward sign for the stored normal
  float confidence = 0;
};

// Number of surface crossings among sorted |beta| values: a new crossing starts after a gap
// larger than `gap`.
int count_crossings(std::vector<float>& v, float gap) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  int k = 1;
  for (size_t i = 1; i < v.size(); ++i)
    if (v[i] - v[i - 1] > gap) ++k;
  return k;
}

Vote decide_vote(std::vector<float>& front, std::vector<float>& back, const Vec3& p, const Vec3& n,
                 const OrientationParams& op) {
  const int kf = count_crossings(front, op.c), kb = count_crossings(back, op.c);
  Vote v;
  if ((kf + kb) % 2 == 1) {
    // The odd side is inward: when the back side is odd the normal already points out.
    v.sign = (kb % 2 == 1) ? 1 : -1;
    v.confidence = 1.0f;
  } else if (kf != kb) {
    v.sign = kf < kb ? 1 : -1;
    v.confidence = 0.5f;
  } else {
    const Vec3 d = p - op.centroid;
    const float len = d.norm();
    const float cosv = len > 0 ? n.dot(d) / len : 0.0f;
    v.sign = cosv >= 0 ? 1 : -1;
    v.confidence = 0.25f * std::abs(cosv);
  }
  return v;
}

// Propagates votes over the neighbour graph: rel[k] = +1 when the stored normals of i and
// nbr[k] agree in sign, -1 when opposed.
std::vector<std::int8_t> reconcile(const std::vector<Vote>& votes, const std::vector<std::vector<std::pair<int, std::int8_t>>>& nbrs) {
  const size_t n = votes.size();
  std::vector<std::int8_t> s(n);
  for (size_t i = 0; i < n; ++i) s[i] = votes[i].sign;
  // Unanimous coplanar neighbours (weight 2) override one sample's own decisive vote
  // (weight <= 1); a split neighbourhood leaves the decision to the sample's own evidence.
  const float mu = 2.0f;
  for (int iter = 0; iter < 12; ++iter) {
    bool changed = false;
    for (size_t i = 0; i < n; ++i) {
      const auto& nb = nbrs[i];
      float agree = 0;
      for (const auto& [j, rel] : nb) agree += static_cast<float>(rel * s[static_cast<size_t>(j)]);
      const float v = votes[i].confidence * votes[i].sign + (nb.empty() ? 0.0f : mu * agree / static_cast<float>(nb.size()));
      const std::int8_t ns = v > 0 ? 1 : (v < 0 ? -1 : votes[i].sign);
      if (ns != s[i]) {
        s[i] = ns;
        changed = true;
      }
    }
    if (!changed) break;
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// The O(N^2) pass: spin images (with the stored normal), SDF-distance histograms and the
// orientation evidence of each sample.
//
// Splatting: each other sample is counted in a grid of twice the resolution per axis (one
// integer increment), and the grid is then folded to the output resolution with the tent
// weights (1/4, 3/4, 3/4, 1/4): the same as a bilinear splat of the point moved to the centre
// of its half-bin, at a quarter of the cost of four scattered float adds per pair. Mass past
// an edge folds into the edge bin.

// |beta| below which a sample lies in the tangent plane up to rounding (unit-cube units).
constexpr float kPlaneEps = 1e-5f;

// Per-pair mapping parameters of one source sample.
struct MapParams {
  float px, py, pz, nx, ny, nz;
  float ka, kb, E;       // spin: fine col = alpha * ka; fine row = half -+ |beta| * kb by the sign of beta
  int sfc, sfr;          // spin fine grid columns, rows
  float R2, kd, ks;      // hist: inside when r2 < R2; fine col = dist * kd, fine row = sdf * ks
  int hfc, hfr;          // hist fine grid columns, rows
  float flag_r2, flag_a2;  // orientation candidates: r2 < flag_r2 or alpha^2 < flag_a2
};

// Fine grids store the even columns of a row first, then the odd ones (fine column m at
// (m % 2) * cols / 2 + m / 2), so the fold to the output resolution reads them contiguously.
inline int fine_col(int m, int cols) { return (m & 1) * (cols / 2) + (m >> 1); }

// Writes for j in [0, n): spin fine-cell index, hist fine-cell index (-1 outside the radius), and
// bit j % 8 of byte j / 8 of `inside` (within the radius) and of `flag` (orientation candidates).
void map_scalar(const MapParams& m, const float* X, const float* Y, const float* Z, const float* S, int n,
                std::int32_t* is, std::int32_t* is2, std::int32_t* ih, std::uint8_t* inside, std::uint8_t* flag) {
  const int half = m.sfr / 2;
  for (int j = 0; j < n; ++j) {
    if (j % 8 == 0) inside[j / 8] = flag[j / 8] = 0;
    const float dx = X[j] - m.px, dy = Y[j] - m.py, dz = Z[j] - m.pz;
    const float b = m.nx * dx + m.ny * dy + m.nz * dz;
    const float r2 = dx * dx + dy * dy + dz * dz;
    const float a2 = std::max(r2 - b * b, 0.0f);
    const int c = fine_col(std::min(static_cast<int>(std::sqrt(a2) * m.ka), m.sfc - 1), m.sfc);
    // Rows mirror exactly under b -> -b (so flipping a normal reverses the rows).
    const float ab = std::abs(b);
    const int q = std::min(static_cast<int>(ab * m.kb), half - 1);
    const int r = b >= 0 ? half + q : half - 1 - q;
    is[j] = r * m.sfc + c;
    // In the plane of the sample (|b| at rounding level: flat neighbours), the side is noise:
    // half a count on each side of the centre line.
    is2[j] = ab < kPlaneEps ? (b >= 0 ? half - 1 : half) * m.sfc + c : is[j];
    if (r2 < m.R2) {
      const int hc = fine_col(std::min(static_cast<int>(std::sqrt(r2) * m.kd), m.hfc - 1), m.hfc);
      const int hr = std::min(static_cast<int>(std::max(S[j], 0.0f) * m.ks), m.hfr - 1);
      ih[j] = hr * m.hfc + hc;
      inside[j / 8] = static_cast<std::uint8_t>(inside[j / 8] | (1u << (j % 8)));
    } else {
      ih[j] = -1;
    }
    if (r2 < m.flag_r2 || a2 < m.flag_a2) flag[j / 8] = static_cast<std::uint8_t>(flag[j / 8] | (1u << (j % 8)));
  }
}

__attribute__((target("avx2,fma"))) void map_avx2(const MapParams& m, const float* X, const float* Y, const float* Z,
                                                  const float* S, int n, std::int32_t* is, std::int32_t* is2,
                                                  std::int32_t* ih, std::uint8_t* inside, std::uint8_t* flag) {
  const __m256i half = _mm256_set1_epi32(m.sfr / 2), half1 = _mm256_set1_epi32(m.sfr / 2 - 1);
  const __m256 eps = _mm256_set1_ps(kPlaneEps), sign = _mm256_set1_ps(-0.0f);
  const __m256 px = _mm256_set1_ps(m.px), py = _mm256_set1_ps(m.py), pz = _mm256_set1_ps(m.pz);
  const __m256 nx = _mm256_set1_ps(m.nx), ny = _mm256_set1_ps(m.ny), nz = _mm256_set1_ps(m.nz);
  const __m256 ka = _mm256_set1_ps(m.ka), kb = _mm256_set1_ps(m.kb);
  const __m256 R2 = _mm256_set1_ps(m.R2), kd = _mm256_set1_ps(m.kd), ks = _mm256_set1_ps(m.ks);
  const __m256 fr2 = _mm256_set1_ps(m.flag_r2), fa2 = _mm256_set1_ps(m.flag_a2), zero = _mm256_setzero_ps();
  const __m256i sc_max = _mm256_set1_epi32(m.sfc - 1);
  const __m256i shalf = _mm256_set1_epi32(m.sfc / 2), hhalf = _mm256_set1_epi32(m.hfc / 2), one = _mm256_set1_epi32(1);
  auto fine_col = [one](__m256i c, __m256i half_cols) __attribute__((target("avx2"))) {
    return _mm256_add_epi32(_mm256_srli_epi32(c, 1), _mm256_mullo_epi32(_mm256_and_si256(c, one), half_cols));
  };
  const __m256i hc_max = _mm256_set1_epi32(m.hfc - 1), hr_max = _mm256_set1_epi32(m.hfr - 1);
  const __m256i sfc = _mm256_set1_epi32(m.sfc), hfc = _mm256_set1_epi32(m.hfc), minus1 = _mm256_set1_epi32(-1);
  int j = 0;
  for (; j + 8 <= n; j += 8) {
    const __m256 dx = _mm256_sub_ps(_mm256_loadu_ps(X + j), px);
    const __m256 dy = _mm256_sub_ps(_mm256_loadu_ps(Y + j), py);
    const __m256 dz = _mm256_sub_ps(_mm256_loadu_ps(Z + j), pz);
    const __m256 b = _mm256_fmadd_ps(nz, dz, _mm256_fmadd_ps(ny, dy, _mm256_mul_ps(nx, dx)));
    const __m256 r2 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
    const __m256 a2 = _mm256_max_ps(_mm256_fnmadd_ps(b, b, r2), zero);
    const __m256i c = fine_col(_mm256_min_epi32(_mm256_cvttps_epi32(_mm256_mul_ps(_mm256_sqrt_ps(a2), ka)), sc_max), shalf);
    const __m256 ab = _mm256_andnot_ps(sign, b);
    const __m256i q = _mm256_min_epi32(_mm256_cvttps_epi32(_mm256_mul_ps(ab, kb)), half1);
    const __m256i pos = _mm256_castps_si256(_mm256_cmp_ps(b, zero, _CMP_GE_OQ));
    const __m256i r = _mm256_blendv_epi8(_mm256_sub_epi32(half1, q), _mm256_add_epi32(half, q), pos);
    const __m256i idx = _mm256_add_epi32(_mm256_mullo_epi32(r, sfc), c);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(is + j), idx);
    const __m256i other = _mm256_add_epi32(_mm256_mullo_epi32(_mm256_blendv_epi8(half, half1, pos), sfc), c);
    const __m256i near = _mm256_castps_si256(_mm256_cmp_ps(ab, eps, _CMP_LT_OQ));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(is2 + j), _mm256_blendv_epi8(idx, other, near));
    const __m256i hc = fine_col(_mm256_min_epi32(_mm256_cvttps_epi32(_mm256_mul_ps(_mm256_sqrt_ps(r2), kd)), hc_max), hhalf);
    const __m256i hr = _mm256_min_epi32(_mm256_cvttps_epi32(_mm256_mul_ps(_mm256_max_ps(_mm256_loadu_ps(S + j), zero), ks)), hr_max);
    const __m256i hidx = _mm256_add_epi32(_mm256_mullo_epi32(hr, hfc), hc);
    const __m256 in = _mm256_cmp_ps(r2, R2, _CMP_LT_OQ);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(ih + j), _mm256_blendv_epi8(minus1, hidx, _mm256_castps_si256(in)));
    inside[j / 8] = static_cast<std::uint8_t>(_mm256_movemask_ps(in));
    const __m256 f = _mm256_or_ps(_mm256_cmp_ps(r2, fr2, _CMP_LT_OQ), _mm256_cmp_ps(a2, fa2, _CMP_LT_OQ));
    flag[j / 8] = static_cast<std::uint8_t>(_mm256_movemask_ps(f));
  }
  if (j < n) map_scalar(m, X + j, Y + j, Z + j, S + j, n - j, is + j, is2 + j, ih + j, inside + j / 8, flag + j / 8);
}

using MapKernel = void (*)(const MapParams&, const float*, const float*, const float*, const float*, int, std::int32_t*,
                           std::int32_t*, std::int32_t*, std::uint8_t*, std::uint8_t*);
MapKernel pick_map_kernel() {
  const CpuFeatures& cpu = cpu_features();
  if (cpu.avx2 && cpu.fma) return map_avx2;
  return map_scalar;
}
const MapKernel kMapKernel = pick_map_kernel();

// Folds a (2 rows) x (2 cols) grid of counts to rows x cols floats with tent weights
// (1/4, 3/4, 3/4, 1/4) per axis; mass past an edge stays in the edge bin. In integers (16 times
// the result, weights 1, 3, 3, 1 per axis) and scaled by 1/16 at the end: every partial sum of
// the float form is a multiple of 1/16 below 2^20 (for fewer than 2^15 samples), so it is exact and this is
// the same float, without the branches on empty cells.
// The fine grid is left zeroed for the next sample (its rows are still in L1 here).
void fold_tent(std::uint32_t* fine, int rows, int cols, float* out, std::vector<std::uint32_t>& tmp) {
  const int fr = 2 * rows;
  tmp.resize(static_cast<size_t>(fr) * cols);  // columns folded, 4 times the weight
  for (int r = 0; r < fr; ++r) {
    std::uint32_t* __restrict e = fine + static_cast<size_t>(r) * 2 * cols;  // fine columns 0, 2, 4, ...
    const std::uint32_t* __restrict od = e + cols;                           // fine columns 1, 3, 5, ...
    std::uint32_t* __restrict t = tmp.data() + static_cast<size_t>(r) * cols;
    if (cols == 1) {
      t[0] = 4 * (e[0] + od[0]);
    } else {
      t[0] = 3 * (e[0] + od[0]) + e[0] + e[1];
      for (int k = 1; k + 1 < cols; ++k) t[k] = 3 * (e[k] + od[k]) + od[k - 1] + e[k + 1];
      t[cols - 1] = 3 * (e[cols - 1] + od[cols - 1]) + od[cols - 2] + od[cols - 1];
    }
    std::fill(e, e + 2 * cols, 0u);
  }
  for (int k = 0; k < rows; ++k) {
    const std::uint32_t* __restrict t0 = tmp.data() + static_cast<size_t>(2 * k) * cols;
    const std::uint32_t* __restrict t1 = t0 + cols;
    const std::uint32_t* __restrict up = k > 0 ? t0 - cols : t0;
    const std::uint32_t* __restrict down = k + 1 < rows ? t1 + cols : t1;
    float* __restrict o = out + static_cast<size_t>(k) * cols;
    for (int c = 0; c < cols; ++c) o[c] = static_cast<float>(3 * (t0[c] + t1[c]) + up[c] + down[c]) * (1.0f / 16.0f);
  }
}

struct PassOutput {
  LocalSignatures* sig = nullptr;  // receives each sample's histograms (with the stored normal)
  std::vector<Vote> votes;
  std::vector<std::vector<std::pair<int, std::int8_t>>> nbrs;
};

// sources: the samples that get histograms (row r of out.sig for sample (*sources)[r]; every
// sample mapped into each); null: all, row i for sample i. Orientation needs all (null).
void pair_pass(const SampleSet& s, const LocalSignatureOptions& o, bool want_images, bool want_orientation,
               const OrientationParams& op, PassOutput& out, const std::vector<int>* sources = nullptr) {
  const int n = s.size();
  const int rows = sources ? static_cast<int>(sources->size()) : n;
  const int sb = o.spin_bins, hs = o.sdf_bins, hd = o.dist_bins;
  if (want_orientation) {
    out.votes.assign(static_cast<size_t>(n), Vote{});
    out.nbrs.assign(static_cast<size_t>(n), {});
  }
  // Structure-of-arrays copies for the vectorized mapping.
  std::vector<float> X(static_cast<size_t>(n)), Y(static_cast<size_t>(n)), Z(static_cast<size_t>(n)), S(static_cast<size_t>(n), 0.0f);
  for (int j = 0; j < n; ++j) {
    X[static_cast<size_t>(j)] = s.P(j, 0);
    Y[static_cast<size_t>(j)] = s.P(j, 1);
    Z[static_cast<size_t>(j)] = s.P(j, 2);
    if (!s.sdf.empty()) S[static_cast<size_t>(j)] = s.sdf[static_cast<size_t>(j)];
  }
  MapParams base{};
  base.E = o.spin_extent;
  base.sfc = 2 * sb;
  base.sfr = 2 * sb;
  base.ka = static_cast<float>(base.sfc) / o.spin_extent;
  base.kb = static_cast<float>(base.sfr) / (2 * o.spin_extent);
  base.R2 = want_images ? o.radius * o.radius : -1.0f;
  base.hfc = 2 * hd;
  base.hfr = 2 * hs;
  base.kd = static_cast<float>(base.hfc) / o.radius;
  base.ks = static_cast<float>(base.hfr) / o.sdf_max;
  base.flag_r2 = want_orientation ? op.near2 : -1.0f;
  base.flag_a2 = want_orientation ? op.c2 : -1.0f;

  // Per source sample, the other samples are mapped in chunks of kChunk (their cell indices stay
  // in L1) and counted at once: one increment per sample in the spin grid (two half counts in
  // the same cell, except in-plane samples, listed and counted after); the SDF-distance cells and
  // the orientation candidates (the few samples near the source) are visited through the set
  // bits of their masks (a branch per sample mispredicted). Integer counts commute and the
  // lists keep the sample order, so the result is the same as one pass in sample order.
  constexpr int kChunk = 512;
  parallel_blocks(rows, o.threads, 64, [&](int begin, int end) {
    std::vector<std::int32_t> is(kChunk), is2(kChunk), ih(kChunk), plane_list(static_cast<size_t>(n) + 1), flag_list(static_cast<size_t>(n) + 1);
    std::vector<std::uint8_t> inside(kChunk / 8), flag(kChunk / 8);
    std::vector<std::uint32_t> spin_fine(static_cast<size_t>(base.sfc) * base.sfr), hist_fine(static_cast<size_t>(base.hfc) * base.hfr);
    std::vector<std::uint32_t> tmp;
    std::vector<float> front, back, spin_img(static_cast<size_t>(sb) * sb), hist_img(static_cast<size_t>(hs) * hd);
    for (int row = begin; row < end; ++row) {
      const int i = sources ? (*sources)[static_cast<size_t>(row)] : row;
      Vec3 nv = s.N.row(i).transpose();
      const float nl = nv.norm();
      nv = nl > 0.5f ? Vec3(nv / nl) : Vec3::UnitZ();  // degenerate normal: any fixed axis
      MapParams m = base;
      m.px = X[static_cast<size_t>(i)];
      m.py = Y[static_cast<size_t>(i)];
      m.pz = Z[static_cast<size_t>(i)];
      m.nx = nv.x();
      m.ny = nv.y();
      m.nz = nv.z();
      // (The fine grids start zeroed: the fold of the previous sample cleared them.)
      std::uint32_t* sf = spin_fine.data();
      std::uint32_t* hf = hist_fine.data();
      int n_plane = 0, n_flag = 0;
      for (int j0 = 0; j0 < n; j0 += kChunk) {
        const int cn = std::min(kChunk, n - j0);
        kMapKernel(m, X.data() + j0, Y.data() + j0, Z.data() + j0, S.data() + j0, cn, is.data(), is2.data(), ih.data(), inside.data(),
                   flag.data());
        if (want_images) {
          for (int t = 0; t < cn; ++t) {
            const std::int32_t a = is[static_cast<size_t>(t)], b = is2[static_cast<size_t>(t)];
            sf[a] += a == b ? 2u : 1u;
            plane_list[static_cast<size_t>(n_plane)] = b;
            n_plane += a != b;
          }
        }
        for (int g = 0; g < (cn + 7) / 8; ++g) {
          for (unsigned b = inside[static_cast<size_t>(g)]; b != 0; b &= b - 1)
            ++hf[ih[static_cast<size_t>(8 * g + __builtin_ctz(b))]];
          for (unsigned b = flag[static_cast<size_t>(g)]; b != 0; b &= b - 1) flag_list[static_cast<size_t>(n_flag++)] = j0 + 8 * g + __builtin_ctz(b);
        }
      }
      if (want_images) {
        for (int k = 0; k < n_plane; ++k) ++sf[plane_list[static_cast<size_t>(k)]];
        fold_tent(sf, sb, sb, spin_img.data(), tmp);
        fold_tent(hf, hs, hd, hist_img.data(), tmp);
        out.sig->set(row, spin_img.data(), hist_img.data());  // both hold the sample itself: never empty
      }
      if (!want_orientation) continue;
      front.clear();
      back.clear();
      auto& nb = out.nbrs[static_cast<size_t>(i)];
      for (int k = 0; k < n_flag; ++k) {
        const int j = flag_list[static_cast<size_t>(k)];
        if (j == i) continue;
        const float dx = X[static_cast<size_t>(j)] - m.px, dy = Y[static_cast<size_t>(j)] - m.py, dz = Z[static_cast<size_t>(j)] - m.pz;
        const float b = m.nx * dx + m.ny * dy + m.nz * dz;
        const float d2 = dx * dx + dy * dy + dz * dz;
        const float a2 = std::max(d2 - b * b, 0.0f);
        const float ab = std::abs(b);
        if (a2 < op.c2 && ab > op.c) (b > 0 ? front : back).push_back(ab);
        if (d2 < op.near2 && ab * ab < 0.09f * a2) {  // nearly coplanar: |beta| < 0.3 alpha
          const float dn = m.nx * s.N(j, 0) + m.ny * s.N(j, 1) + m.nz * s.N(j, 2);
          if (std::abs(dn) > 0.7f * s.N.row(j).norm() && nb.size() < 32) nb.emplace_back(j, dn > 0 ? 1 : -1);
        }
      }
      out.votes[static_cast<size_t>(i)] = decide_vote(front, back, Vec3(m.px, m.py, m.pz), nv, op);
    }
  });
}

// ---------------------------------------------------------------------------------------------
// SIMD kernels: weighted sums of minima over the spin and SDF-distance parts of two rows.

struct PartSums {
  std::int32_t spin, hist;
};

using SimKernel = PartSums (*)(const std::uint16_t*, const std::uint16_t*, const std::int16_t*, std::size_t, std::size_t);

PartSums sim_generic(const std::uint16_t* a, const std::uint16_t* b, const std::int16_t* w, std::size_t spin_n,
                     std::size_t total_n) {
  std::int32_t s = 0, h = 0;
  for (std::size_t k = 0; k < spin_n; ++k) s += static_cast<std::int32_t>(std::min(a[k], b[k])) * w[k];
  for (std::size_t k = spin_n; k < total_n; ++k) h += static_cast<std::int32_t>(std::min(a[k], b[k])) * w[k];
  return {s, h};
}

__attribute__((target("avx2"))) inline std::int32_t hsum256(__m256i v) {
  __m128i x = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  x = _mm_add_epi32(x, _mm_shuffle_epi32(x, 0x4e));
  x = _mm_add_epi32(x, _mm_shuffle_epi32(x, 0xb1));
  return _mm_cvtsi128_si32(x);
}

__attribute__((target("avx2"))) std::int32_t part_avx2(const std::uint16_t* a, const std::uint16_t* b,
                                                        const std::int16_t* w, std::size_t from, std::size_t to) {
  __m256i acc0 = _mm256_setzero_si256(), acc1 = _mm256_setzero_si256();
  std::size_t k = from;
  for (; k + 32 <= to; k += 32) {
    const __m256i m0 = _mm256_min_epu16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + k)),
                                        _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + k)));
    const __m256i m1 = _mm256_min_epu16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + k + 16)),
                                        _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + k + 16)));
    acc0 = _mm256_add_epi32(acc0, _mm256_madd_epi16(m0, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(w + k))));
    acc1 = _mm256_add_epi32(acc1, _mm256_madd_epi16(m1, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(w + k + 16))));
  }
  return hsum256(_mm256_add_epi32(acc0, acc1));
}

__attribute__((target("avx2"))) PartSums sim_avx2(const std::uint16_t* a, const std::uint16_t* b, const std::int16_t* w,
                                                  std::size_t spin_n, std::size_t total_n) {
  return {part_avx2(a, b, w, 0, spin_n), part_avx2(a, b, w, spin_n, total_n)};
}

__attribute__((target("avx512f,avx512bw"))) std::int32_t part_avx512(const std::uint16_t* a, const std::uint16_t* b,
                                                                     const std::int16_t* w, std::size_t from,
                                                                     std::size_t to) {
  __m512i acc0 = _mm512_setzero_si512(), acc1 = _mm512_setzero_si512();
  std::size_t k = from;
  for (; k + 64 <= to; k += 64) {
    const __m512i m0 = _mm512_min_epu16(_mm512_loadu_si512(a + k), _mm512_loadu_si512(b + k));
    const __m512i m1 = _mm512_min_epu16(_mm512_loadu_si512(a + k + 32), _mm512_loadu_si512(b + k + 32));
    acc0 = _mm512_add_epi32(acc0, _mm512_madd_epi16(m0, _mm512_loadu_si512(w + k)));
    acc1 = _mm512_add_epi32(acc1, _mm512_madd_epi16(m1, _mm512_loadu_si512(w + k + 32)));
  }
  if (k < to) {  // parts are multiples of 32 values
    const __m512i m0 = _mm512_min_epu16(_mm512_loadu_si512(a + k), _mm512_loadu_si512(b + k));
    acc0 = _mm512_add_epi32(acc0, _mm512_madd_epi16(m0, _mm512_loadu_si512(w + k)));
  }
  // (_mm512_reduce_add_epi32 trips a -Wuninitialized false positive in GCC 12's headers.)
  alignas(64) std::int32_t lanes[16];
  _mm512_store_si512(lanes, _mm512_add_epi32(acc0, acc1));
  std::int32_t s = 0;
  for (int l = 0; l < 16; ++l) s += lanes[l];
  return s;
}

__attribute__((target("avx512f,avx512bw"))) PartSums sim_avx512(const std::uint16_t* a, const std::uint16_t* b,
                                                                const std::int16_t* w, std::size_t spin_n,
                                                                std::size_t total_n) {
  return {part_avx512(a, b, w, 0, spin_n), part_avx512(a, b, w, spin_n, total_n)};
}

SimKernel pick_kernel() {
  const CpuFeatures& cpu = cpu_features();
  if (cpu.avx512bw && cpu.avx512f) return sim_avx512;
  if (cpu.avx2) return sim_avx2;
  return sim_generic;
}

const SimKernel kSimKernel = pick_kernel();

// ---------------------------------------------------------------------------------------------
// Blob format (little-endian), version 1:
//   "ILS1" | u32 version=1 | u32 n | u16 spin_bins, sdf_bins, dist_bins | u16 bits (8)
//   | f32 spin_extent, radius, sdf_max, attenuation
//   | per sample, per histogram (spin then SDF-distance): f32 max bin mass m, a bitmap of the
//     non-zero bins (ceil(bins / 8) bytes), one byte per non-zero bin c in [1, 255] meaning
//     mass m * (c / 255)^2 (square-root companding: fine steps for small bins)
//   | u64 FNV-1a of everything before it.
// On load each histogram is renormalized and requantized to kQuant counts; the coarser levels
// are rebuilt.

constexpr char kMagic[4] = {'I', 'L', 'S', '1'};
constexpr std::uint32_t kVersion = 1;

struct Writer {
  std::vector<std::uint8_t> out;
  template <class T>
  void put(T v) {
    std::uint8_t b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    out.insert(out.end(), b, b + sizeof(T));
  }
};

struct Reader {
  const std::uint8_t* p;
  std::size_t n, pos = 0;
  template <class T>
  T get(const char* what) {
    if (pos + sizeof(T) > n) throw InputError(std::string("local signature blob: truncated while reading ") + what);
    T v;
    std::memcpy(&v, p + pos, sizeof(T));
    pos += sizeof(T);
    return v;
  }
  const std::uint8_t* take(std::size_t k, const char* what) {
    if (pos + k > n) throw InputError(std::string("local signature blob: truncated while reading ") + what);
    const std::uint8_t* r = p + pos;
    pos += k;
    return r;
  }
};

void encode_hist(const std::uint16_t* h, int bins, Writer& w) {
  std::uint16_t mx = 0;
  for (int k = 0; k < bins; ++k) mx = std::max(mx, h[k]);
  const float m = static_cast<float>(mx) / LocalSignatures::kQuant;
  w.put<float>(m);
  const size_t bm = static_cast<size_t>((bins + 7) / 8);
  const size_t bitmap_at = w.out.size();
  w.out.resize(w.out.size() + bm, 0);
  for (int k = 0; k < bins; ++k) {
    if (h[k] == 0 || mx == 0) continue;
    const float c = std::round(255.0f * std::sqrt(static_cast<float>(h[k]) / mx));
    const auto cb = static_cast<std::uint8_t>(std::clamp(c, 1.0f, 255.0f));
    w.out[bitmap_at + static_cast<size_t>(k / 8)] |= static_cast<std::uint8_t>(1u << (k % 8));
    w.out.push_back(cb);
  }
}

// Decodes one histogram straight to counts summing to kQuant: masses m (c / 255)^2, scaled to
// the total, rounded; the rounding residual (at most half the non-zero bins) moves the first
// bins by one count each.
void decode_hist(Reader& r, int bins, std::uint16_t* out, std::vector<int>& nz, std::vector<float>& mass, const char* what) {
  const float m = r.get<float>(what);
  if (!std::isfinite(m) || !(m > 0) || m > 1.0001f) throw InputError(std::string("local signature blob: bad bin scale in ") + what);
  const std::uint8_t* bitmap = r.take(static_cast<size_t>((bins + 7) / 8), what);
  nz.clear();
  mass.clear();
  double total = 0;
  for (int k = 0; k < bins; ++k) {
    out[k] = 0;
    if (!(bitmap[k / 8] & (1u << (k % 8)))) continue;
    const float c = r.get<std::uint8_t>(what) / 255.0f;
    if (c == 0) throw InputError(std::string("local signature blob: zero code for a non-empty bin in ") + what);
    nz.push_back(k);
    mass.push_back(c * c);
    total += c * c;
  }
  if (nz.empty()) throw InputError(std::string("local signature blob: empty ") + what);
  const double scale = LocalSignatures::kQuant / total;
  int sum = 0;
  for (size_t e = 0; e < nz.size(); ++e) {
    const int v = static_cast<int>(std::lround(mass[e] * scale));
    out[nz[e]] = static_cast<std::uint16_t>(std::min(v, LocalSignatures::kQuant));
    sum += out[nz[e]];
  }
  for (size_t e = 0; sum != LocalSignatures::kQuant; e = (e + 1) % nz.size()) {
    std::uint16_t& v = out[nz[e]];
    if (sum < LocalSignatures::kQuant) {
      ++v;
      ++sum;
    } else if (v > 0) {  // sum > kQuant >= 0: some bin is positive, so this ends
      --v;
      --sum;
    }
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// SignatureRowAllocator

namespace {
constexpr std::size_t kHugePage = std::size_t{2} << 20;
constexpr std::size_t kHugeFrom = std::size_t{4} << 20;  // smaller blocks: plain operator new
}  // namespace

std::uint16_t* SignatureRowAllocator::allocate(std::size_t n) {
  if (n > std::numeric_limits<std::size_t>::max() / sizeof(std::uint16_t) - kHugePage) throw std::bad_array_new_length();
  const std::size_t bytes = n * sizeof(std::uint16_t);
  if (bytes < kHugeFrom) return static_cast<std::uint16_t*>(::operator new(bytes));
  const std::size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, rounded);
  if (p == nullptr) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  madvise(p, rounded, MADV_HUGEPAGE);  // a hint: without huge pages the block works as is
#endif
  return static_cast<std::uint16_t*>(p);
}

void SignatureRowAllocator::deallocate(std::uint16_t* p, std::size_t n) noexcept {
  if (n * sizeof(std::uint16_t) < kHugeFrom) {
    ::operator delete(p);
  } else {
    std::free(p);
  }
}

// ---------------------------------------------------------------------------------------------
// LocalSignatures

LocalSignatures::LocalSignatures(const Layout& layout, int n) : layout_(layout), n_(n) {
  auto bad = [](const std::string& m) { throw InputError("local signature layout: " + m); };
  for (int b : {layout.spin_bins, layout.sdf_bins, layout.dist_bins})
    if (!is_pow2(b) || b < 2 || b > 256) bad("bins must be powers of two in [2, 256]");
  if (!(layout.spin_extent > 0) || !std::isfinite(layout.spin_extent) || !(layout.radius > 0) ||
      !std::isfinite(layout.radius) || !(layout.sdf_max > 0) || !std::isfinite(layout.sdf_max))
    bad("extents must be positive");
  if (!(layout.attenuation > 0) || !(layout.attenuation <= 1)) bad("attenuation must be in (0, 1]");
  if (n < 0) bad("negative sample count");

  auto part = [&](int rows, int cols, std::vector<std::int16_t>& w, std::int32_t& wtotal, std::int32_t& wtop) {
    const auto dims = pyramid_dims(rows, cols);
    std::int32_t total = 0;
    for (size_t l = 0; l < dims.size(); ++l) {
      const auto wl = static_cast<std::int16_t>(std::lround(1024.0 * std::pow(layout.attenuation, static_cast<double>(l))));
      w.insert(w.end(), static_cast<size_t>(dims[l].first * dims[l].second), wl);
      total += wl;
    }
    wtop = static_cast<std::int32_t>(std::lround(1024.0 * std::pow(layout.attenuation, static_cast<double>(dims.size()))));
    total += wtop;
    wtotal = total;
    while (w.size() % 32 != 0) w.push_back(0);
  };
  std::vector<std::int16_t> ws, wh;
  part(layout.spin_bins, layout.spin_bins, ws, spin_wtotal_, spin_wtop_);
  part(layout.sdf_bins, layout.dist_bins, wh, hist_wtotal_, hist_wtop_);
  spin_padded_ = ws.size();
  stride_ = ws.size() + wh.size();
  weights_ = ws;
  weights_.insert(weights_.end(), wh.begin(), wh.end());
  data_.assign(static_cast<size_t>(n) * stride_, 0);
}

void LocalSignatures::build_levels(std::uint16_t* row) const {
  auto part = [](std::uint16_t* p, int rows, int cols) {
    const auto dims = pyramid_dims(rows, cols);
    for (size_t l = 0; l + 1 < dims.size(); ++l) {
      std::uint16_t* next = p + dims[l].first * dims[l].second;
      coarsen(p, dims[l].first, dims[l].second, next);
      p = next;
    }
  };
  part(row, layout_.spin_bins, layout_.spin_bins);
  part(row + spin_padded_, layout_.sdf_bins, layout_.dist_bins);
}

void LocalSignatures::flip_spin(int i) {
  std::uint16_t* r = mutable_row(i);
  const int sb = layout_.spin_bins;
  for (int a = 0, b = sb - 1; a < b; ++a, --b)
    std::swap_ranges(r + static_cast<size_t>(a) * sb, r + static_cast<size_t>(a + 1) * sb, r + static_cast<size_t>(b) * sb);
  build_levels(r);
}

void LocalSignatures::set(int i, const float* spin, const float* hist) {
  if (i < 0 || i >= n_) throw InputError("local signatures: sample index " + std::to_string(i) + " out of range");
  const int ns = layout_.spin_bins * layout_.spin_bins, nh = layout_.sdf_bins * layout_.dist_bins;
  // On the bits, without a branch per bin: a bin is bad when negative (sign set on a non-zero
  // magnitude; -0 is fine) or not finite (exponent all ones), and the mass is positive when some
  // magnitude is not zero.
  auto check = [](const float* v, int k, const char* what) {
    std::uint32_t bad = 0, any = 0;
    auto bin = [&](float x) {
      const std::uint32_t b = std::bit_cast<std::uint32_t>(x), mag = b & 0x7FFFFFFFu;
      bad |= ((b >> 31) & static_cast<std::uint32_t>(mag != 0)) | static_cast<std::uint32_t>(mag >= 0x7F800000u);
      any |= mag;
    };
    for (int j = 0; j < k; ++j) bin(v[j]);
    if (bad) throw InputError(std::string("local signatures: negative or non-finite bin in ") + what);
    if (!any) throw InputError(std::string("local signatures: zero mass in ") + what);
  };
  check(spin, ns, "spin image");
  check(hist, nh, "SDF-distance histogram");
  std::uint16_t* r = mutable_row(i);
  std::fill(r, r + stride_, 0);
  thread_local std::vector<float> fb;  // scratch reused across calls (set() runs once per sample)
  thread_local std::vector<int> ib;
  quantize_exact(spin, ns, kQuant, r, fb, ib);
  quantize_exact(hist, nh, kQuant, r + spin_padded_, fb, ib);
  build_levels(r);
}

std::vector<float> LocalSignatures::spin_image(int i) const {
  const int ns = layout_.spin_bins * layout_.spin_bins;
  std::vector<float> v(static_cast<size_t>(ns));
  const std::uint16_t* r = row(i);
  for (int k = 0; k < ns; ++k) v[static_cast<size_t>(k)] = static_cast<float>(r[k]) / kQuant;
  return v;
}

std::vector<float> LocalSignatures::sdf_distance_histogram(int i) const {
  const int nh = layout_.sdf_bins * layout_.dist_bins;
  std::vector<float> v(static_cast<size_t>(nh));
  const std::uint16_t* r = row(i) + spin_padded_;
  for (int k = 0; k < nh; ++k) v[static_cast<size_t>(k)] = static_cast<float>(r[k]) / kQuant;
  return v;
}

std::vector<std::uint8_t> LocalSignatures::to_bytes() const {
  Writer w;
  w.out.insert(w.out.end(), kMagic, kMagic + 4);
  w.put<std::uint32_t>(kVersion);
  w.put<std::uint32_t>(static_cast<std::uint32_t>(n_));
  w.put<std::uint16_t>(static_cast<std::uint16_t>(layout_.spin_bins));
  w.put<std::uint16_t>(static_cast<std::uint16_t>(layout_.sdf_bins));
  w.put<std::uint16_t>(static_cast<std::uint16_t>(layout_.dist_bins));
  w.put<std::uint16_t>(8);
  w.put<float>(layout_.spin_extent);
  w.put<float>(layout_.radius);
  w.put<float>(layout_.sdf_max);
  w.put<float>(layout_.attenuation);
  const int ns = layout_.spin_bins * layout_.spin_bins, nh = layout_.sdf_bins * layout_.dist_bins;
  w.out.reserve(w.out.size() + static_cast<size_t>(n_) * static_cast<size_t>(ns + nh) / 2);
  for (int i = 0; i < n_; ++i) {
    encode_hist(row(i), ns, w);
    encode_hist(row(i) + spin_padded_, nh, w);
  }
  w.put<std::uint64_t>(fnv1a64(w.out.data(), w.out.size()));
  return std::move(w.out);
}

LocalSignatures LocalSignatures::from_bytes(const std::uint8_t* data, std::size_t size) {
  if (data == nullptr && size > 0) throw InputError("local signature blob: null data");
  if (size < 4 + 4 + 4 + 8 + 16 + 8) throw InputError("local signature blob: too short (" + std::to_string(size) + " bytes)");
  if (std::memcmp(data, kMagic, 4) != 0) throw InputError("local signature blob: bad magic (not a local signature blob)");
  std::uint64_t stored;
  std::memcpy(&stored, data + size - 8, 8);
  if (fnv1a64(data, size - 8) != stored) throw InputError("local signature blob: checksum mismatch (corrupted)");
  Reader r{data, size - 8, 4};
  const auto version = r.get<std::uint32_t>("version");
  if (version != kVersion) throw InputError("local signature blob: unsupported version " + std::to_string(version));
  const auto n = r.get<std::uint32_t>("count");
  Layout L;
  L.spin_bins = r.get<std::uint16_t>("spin bins");
  L.sdf_bins = r.get<std::uint16_t>("sdf bins");
  L.dist_bins = r.get<std::uint16_t>("distance bins");
  const auto bits = r.get<std::uint16_t>("bits");
  L.spin_extent = r.get<float>("spin extent");
  L.radius = r.get<float>("radius");
  L.sdf_max = r.get<float>("sdf max");
  L.attenuation = r.get<float>("attenuation");
  if (bits != 8) throw InputError("local signature blob: unsupported bit depth " + std::to_string(bits));
  if (n > 10'000'000) throw InputError("local signature blob: implausible sample count " + std::to_string(n));
  LocalSignatures out(L, 0);  // validates the layout
  const int ns = L.spin_bins * L.spin_bins, nh = L.sdf_bins * L.dist_bins;
  // Every sample needs at least its two scales and bitmaps.
  const size_t min_per = 8 + static_cast<size_t>((ns + 7) / 8 + (nh + 7) / 8);
  if (static_cast<size_t>(n) * min_per > r.n - r.pos) throw InputError("local signature blob: truncated (too short for its sample count)");
  out = LocalSignatures(L, static_cast<int>(n));
  std::vector<int> nz;
  std::vector<float> mass;
  for (int i = 0; i < static_cast<int>(n); ++i) {
    std::uint16_t* row = out.mutable_row(i);
    decode_hist(r, ns, row, nz, mass, "spin image");
    decode_hist(r, nh, row + out.spin_padded(), nz, mass, "SDF-distance histogram");
    out.build_levels(row);
  }
  if (r.pos != r.n) throw InputError("local signature blob: " + std::to_string(r.n - r.pos) + " unexpected trailing bytes");
  return out;
}

// ---------------------------------------------------------------------------------------------

SignaturePairSimilarity signature_similarity(const LocalSignatures& a, int i, const LocalSignatures& b, int j) {
  const PartSums s = kSimKernel(a.row(i), b.row(j), a.weights(), a.spin_padded(), a.stride());
  constexpr float Q = LocalSignatures::kQuant;
  SignaturePairSimilarity r;
  r.spin = (static_cast<float>(s.spin) + Q * static_cast<float>(a.spin_weight_top())) / (Q * static_cast<float>(a.spin_weight_total()));
  r.hist = (static_cast<float>(s.hist) + Q * static_cast<float>(a.hist_weight_top())) / (Q * static_cast<float>(a.hist_weight_total()));
  return r;
}

float pyramid_match_2d(const float* a, const float* b, int rows, int cols, float attenuation) {
  if (!is_pow2(rows) || !is_pow2(cols)) throw InputError("pyramid_match_2d: sizes must be powers of two");
  std::vector<double> la(a, a + rows * cols), lb(b, b + rows * cols);
  double num = 0, den = 0, w = 1;
  while (true) {
    double ma = 0, mb = 0, mn = 0;
    for (size_t k = 0; k < la.size(); ++k) {
      ma += la[k];
      mb += lb[k];
      mn += std::min(la[k], lb[k]);
    }
    const double m = std::max(ma, mb);
    if (!(ma > 0) || !(mb > 0)) throw InputError("pyramid_match_2d: a histogram has zero mass");
    num += w * mn / m;
    den += w;
    if (rows * cols == 1) break;
    const int r2 = std::max(1, rows / 2), c2 = std::max(1, cols / 2);
    std::vector<double> na(static_cast<size_t>(r2 * c2)), nb(static_cast<size_t>(r2 * c2));
    const int fr = rows / r2, fc = cols / c2;
    for (int r = 0; r < r2; ++r)
      for (int c = 0; c < c2; ++c) {
        double sa = 0, sb = 0;
        for (int x = 0; x < fr; ++x)
          for (int y = 0; y < fc; ++y) {
            sa += la[static_cast<size_t>((r * fr + x) * cols + c * fc + y)];
            sb += lb[static_cast<size_t>((r * fr + x) * cols + c * fc + y)];
          }
        na[static_cast<size_t>(r * c2 + c)] = sa;
        nb[static_cast<size_t>(r * c2 + c)] = sb;
      }
    la.swap(na);
    lb.swap(nb);
    rows = r2;
    cols = c2;
    w *= attenuation;
  }
  return static_cast<float>(num / den);
}

std::vector<std::int8_t> orient_normals(const SampleSet& samples, int threads) {
  check_samples(samples, false);
  const OrientationParams op = orientation_params(samples);
  LocalSignatureOptions o;
  o.threads = threads;
  PassOutput out;
  pair_pass(samples, o, false, true, op, out);
  return reconcile(out.votes, out.nbrs);
}

LocalSignatureResult compute_local_signatures_of(const SampleSet& samples, const std::vector<int>& sources,
                                                 const LocalSignatureOptions& options) {
  check_options(options);
  check_samples(samples, true);
  const int n = samples.size();
  for (int i : sources)
    if (i < 0 || i >= n)
      throw InputError("local signatures: source sample " + std::to_string(i) + " is not one of the " + std::to_string(n) + " samples");
  LocalSignatureResult res;
  res.signatures = LocalSignatures(layout_of(options), static_cast<int>(sources.size()));
  res.normal_sign.assign(sources.size(), 1);
  if (sources.empty()) return res;
  if (options.orientation == NormalOrientation::kAuto) {
    // Oriented over all samples (the votes of compute_local_signatures' pass, without images),
    // then each source's spin image mirrored where its sign is -1: the same rows as that
    // function's.
    const std::vector<std::int8_t> sign = orient_normals(samples, options.threads);
    for (size_t r = 0; r < sources.size(); ++r) res.normal_sign[r] = sign[static_cast<size_t>(sources[r])];
  }
  PassOutput out;
  out.sig = &res.signatures;
  pair_pass(samples, options, true, false, OrientationParams{}, out, &sources);  // (no orientation: unused)
  for (size_t r = 0; r < sources.size(); ++r)
    if (res.normal_sign[r] < 0) res.signatures.flip_spin(static_cast<int>(r));
  return res;
}

LocalSignatureResult compute_local_signatures(const SampleSet& samples, const LocalSignatureOptions& options) {
  check_options(options);
  check_samples(samples, true);
  const int n = samples.size();
  LocalSignatureResult res;
  res.signatures = LocalSignatures(layout_of(options), n);
  res.normal_sign.assign(static_cast<size_t>(n), 1);
  if (n == 0) return res;

  const bool orient = options.orientation == NormalOrientation::kAuto;
  const OrientationParams op = orientation_params(samples);
  PassOutput out;
  out.sig = &res.signatures;
  pair_pass(samples, options, true, orient, op, out);
  if (orient) {
    res.normal_sign = reconcile(out.votes, out.nbrs);
    for (int i = 0; i < n; ++i)
      if (res.normal_sign[static_cast<size_t>(i)] < 0) res.signatures.flip_spin(i);
  }
  return res;
}

}  // namespace inspire
