#include "search/correspondence.h"

#include <immintrin.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <random>
#include <string>

#include "core/error.h"

namespace inspire {

namespace {

using Clock = std::chrono::steady_clock;

template <class Fn>
void parallel_blocks(int n, int threads, int grain, const Fn& fn) {
  if (n <= 0) return;
  if (threads == 1 || n <= grain) {
    fn(0, n);
    return;
  }
  auto body = [&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, n, grain),
                      [&](const tbb::blocked_range<int>& r) { fn(r.begin(), r.end()); });
  };
  if (threads > 1) {
    tbb::task_arena arena(threads);
    arena.execute(body);
  } else {
    body();
  }
}

void check_compatible(const LocalSignatures& model, const LocalSignatures& query) {
  if (!model.compatible(query))
    throw InputError(
        "correspondence: the library model's local signatures and the query's were computed with different "
        "settings (bins, extents, radius, SDF range or attenuation); re-index the library");
}

// ---------------------------------------------------------------------------------------------
// Feature map: per part, sqrt(w_l / W) * sqrt(count / Q) for every stored value of level l, so
// that <phi_a, phi_b> + w_top / W is the pyramid-weighted Bhattacharyya coefficient.

struct PartMap {
  std::size_t begin = 0, end = 0;  // range of the part in a signature row
  std::vector<float> scale;        // per stored value (end - begin): sqrt(w / (W Q)), 0 on padding
  float top = 0;                   // w_top / W: the implicit 1 x 1 level
};

PartMap part_map(const LocalSignatures& s, bool spin) {
  PartMap m;
  m.begin = spin ? 0 : s.spin_padded();
  m.end = spin ? s.spin_padded() : s.stride();
  const double W = spin ? s.spin_weight_total() : s.hist_weight_total();
  const double top = spin ? s.spin_weight_top() : s.hist_weight_top();
  m.scale.resize(m.end - m.begin);
  for (std::size_t k = m.begin; k < m.end; ++k)
    m.scale[k - m.begin] = static_cast<float>(std::sqrt(s.weights()[k] / (W * LocalSignatures::kQuant)));
  m.top = static_cast<float>(top / W);
  return m;
}

// sqrt of counts 0..kQuant, so the feature of a count is one table lookup.
const std::vector<float>& sqrt_table() {
  static const std::vector<float> t = [] {
    std::vector<float> v(LocalSignatures::kQuant + 1);
    for (int i = 0; i <= LocalSignatures::kQuant; ++i) v[static_cast<size_t>(i)] = std::sqrt(static_cast<float>(i));
    return v;
  }();
  return t;
}

// The principal subspace of one part's features over the query, and the query's coordinates.
struct PartSpace {
  PartMap map;
  std::vector<int> active;     // per stored value of the part: index into the active dims, or -1
  int dims = 0;                // d (components kept)
  int active_dims = 0;         // D
  Eigen::MatrixXf U;           // D x d, orthonormal columns
  Eigen::VectorXf mu;          // D: mean query feature
  Eigen::VectorXf Umu;         // d: U^T mu
  std::vector<float> coords;   // (d + 1) x Mp row-major: U^T (phi_q - mu), then a row of ones
};

// Sparse feature of one row's part: (active index, value) pairs.
void sparse_feature(const std::uint16_t* row, const PartSpace& ps, std::vector<std::pair<int, float>>& out) {
  out.clear();
  const auto& st = sqrt_table();
  const std::uint16_t* p = row + ps.map.begin;
  const std::size_t n = ps.map.end - ps.map.begin;
  for (std::size_t k = 0; k < n; ++k) {
    if (p[k] == 0) continue;
    const int a = ps.active[k];
    if (a < 0) continue;
    out.emplace_back(a, ps.map.scale[k] * st[p[k]]);
  }
}

// Orthonormal basis of the columns of Y (thin QR).
Eigen::MatrixXf orthonormalize(const Eigen::MatrixXf& Y) {
  Eigen::HouseholderQR<Eigen::MatrixXf> qr(Y);
  return qr.householderQ() * Eigen::MatrixXf::Identity(Y.rows(), Y.cols());
}

PartSpace build_space(const LocalSignatures& q, bool spin, int want_dims, int fit_samples, std::uint64_t seed, int Mp) {
  PartSpace ps;
  ps.map = part_map(q, spin);
  const std::size_t n = ps.map.end - ps.map.begin;
  const int M = q.size();
  // Active dims: values non-zero in some query sample (others never meet a query feature).
  std::vector<char> used(n, 0);
  for (int i = 0; i < M; ++i) {
    const std::uint16_t* p = q.row(i) + ps.map.begin;
    for (std::size_t k = 0; k < n; ++k) used[k] |= (p[k] != 0);
  }
  ps.active.assign(n, -1);
  int D = 0;
  for (std::size_t k = 0; k < n; ++k)
    if (used[k] && ps.map.scale[k] > 0) ps.active[k] = D++;
  ps.active_dims = D;
  const int d = std::max(1, std::min(want_dims, std::max(1, std::min(D, M))));
  ps.dims = d;

  // Dense features of the fitting subset, and the mean over all samples.
  std::vector<std::pair<int, float>> sf;
  ps.mu = Eigen::VectorXf::Zero(std::max(D, 1));
  for (int i = 0; i < M; ++i) {
    sparse_feature(q.row(i), ps, sf);
    for (auto [a, v] : sf) ps.mu[a] += v;
  }
  if (M > 0) ps.mu /= static_cast<float>(M);
  std::vector<int> fit(static_cast<size_t>(M));
  for (int i = 0; i < M; ++i) fit[static_cast<size_t>(i)] = i;
  if (fit_samples > 0 && fit_samples < M) {
    std::mt19937_64 rng(seed);
    std::shuffle(fit.begin(), fit.end(), rng);
    fit.resize(static_cast<size_t>(fit_samples));
    std::sort(fit.begin(), fit.end());
  }
  const int nf = static_cast<int>(fit.size());
  Eigen::MatrixXf X = Eigen::MatrixXf::Zero(std::max(nf, 1), std::max(D, 1));
  for (int r = 0; r < nf; ++r) {
    sparse_feature(q.row(fit[static_cast<size_t>(r)]), ps, sf);
    for (auto [a, v] : sf) X(r, a) = v;
    X.row(r) -= ps.mu.transpose();
  }

  // Randomized subspace iteration (Halko, Martinsson & Tropp 2011) on C = X^T X.
  const int l = std::min(std::max(D, 1), d + 8);
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ull);
  std::normal_distribution<float> g(0.0f, 1.0f);
  Eigen::MatrixXf Y(std::max(D, 1), l);
  for (int c = 0; c < l; ++c)
    for (int r = 0; r < Y.rows(); ++r) Y(r, c) = g(rng);
  for (int it = 0; it < 3; ++it) {
    Y = orthonormalize(Y);
    const Eigen::MatrixXf XY = X * Y;
    Y = X.transpose() * XY;
  }
  const Eigen::MatrixXf Qb = orthonormalize(Y);
  const Eigen::MatrixXf XQ = X * Qb;
  const Eigen::MatrixXf B = XQ.transpose() * XQ;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXf> es(B);
  // Eigenvalues ascending: take the last d.
  ps.U = Qb * es.eigenvectors().rightCols(d);
  ps.Umu = ps.U.transpose() * ps.mu;

  // Query coordinates, (d + 1) x Mp, transposed for the scan kernel.
  ps.coords.assign(static_cast<size_t>(d + 1) * static_cast<size_t>(Mp), 0.0f);
  Eigen::VectorXf c(d);
  for (int j = 0; j < M; ++j) {
    sparse_feature(q.row(j), ps, sf);
    c = -ps.Umu;
    for (auto [a, v] : sf) c += v * ps.U.row(a).transpose();
    for (int k = 0; k < d; ++k) ps.coords[static_cast<size_t>(k) * Mp + static_cast<size_t>(j)] = c[k];
    ps.coords[static_cast<size_t>(d) * Mp + static_cast<size_t>(j)] = 1.0f;
  }
  return ps;
}

// Library row coordinates: [U^T phi_p, phi_p . mu + top] (d + 1 floats).
void model_coords(const std::uint16_t* row, const PartSpace& ps, std::vector<std::pair<int, float>>& sf, float* out) {
  sparse_feature(row, ps, sf);
  const int d = ps.dims;
  std::fill(out, out + d + 1, 0.0f);
  float m = ps.map.top;
  for (auto [a, v] : sf) {
    const float* u = ps.U.data() + a;  // column-major: U(a, k) at a + k * D
    for (int k = 0; k < d; ++k) out[k] += v * u[static_cast<size_t>(k) * ps.active_dims];
    m += v * ps.mu[a];
  }
  out[d] = m;
}

// ---------------------------------------------------------------------------------------------
// Top-k of one row: a min-heap of (value, index).

struct TopK {
  int k = 0, size = 0;
  float* val = nullptr;
  int* idx = nullptr;
  float threshold() const { return size < k ? -std::numeric_limits<float>::infinity() : val[0]; }
  void push(float v, int i) {
    if (size < k) {
      int c = size++;
      while (c > 0) {  // sift up
        const int p = (c - 1) / 2;
        if (val[p] <= v) break;
        val[c] = val[p];
        idx[c] = idx[p];
        c = p;
      }
      val[c] = v;
      idx[c] = i;
      return;
    }
    if (v <= val[0]) return;
    int c = 0;  // replace the root, sift down
    while (true) {
      int l = 2 * c + 1;
      if (l >= k) break;
      if (l + 1 < k && val[l + 1] < val[l]) ++l;
      if (val[l] >= v) break;
      val[c] = val[l];
      idx[c] = idx[l];
      c = l;
    }
    val[c] = v;
    idx[c] = i;
  }
};

// Scans R library rows against all Mp query columns: approx = max(s, 0) * max(h, 0) with
// s = A_s[r] . CS[:, j], h = A_h[r] . CH[:, j]; pushes columns j < M above each row's
// threshold into heaps[r].
struct ScanArgs {
  const float* As;  // R x ds1
  const float* Ah;  // R x dh1
  int ds1, dh1;
  const float* CS;  // ds1 x Mp
  const float* CH;  // dh1 x Mp
  int M, Mp;
  TopK* heaps;      // R
};

template <int R>
void scan_scalar(const ScanArgs& a) {
  for (int j = 0; j < a.M; ++j)
    for (int r = 0; r < R; ++r) {
      float s = 0, h = 0;
      for (int k = 0; k < a.ds1; ++k) s += a.As[r * a.ds1 + k] * a.CS[static_cast<size_t>(k) * a.Mp + j];
      for (int k = 0; k < a.dh1; ++k) h += a.Ah[r * a.dh1 + k] * a.CH[static_cast<size_t>(k) * a.Mp + j];
      const float v = std::max(s, 0.0f) * std::max(h, 0.0f);
      if (v > a.heaps[r].threshold()) a.heaps[r].push(v, j);
    }
}

#define INSPIRE_REP8(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7)
#define INSPIRE_REP4(X) X(0) X(1) X(2) X(3)

__attribute__((target("avx512f"))) void scan_avx512(const ScanArgs& a) {
  const int ds1 = a.ds1, dh1 = a.dh1;
  const __m512 zero = _mm512_setzero_ps();
  for (int j = 0; j < a.Mp; j += 16) {
#define DECL(r) __m512 s##r = zero, h##r = zero;
    INSPIRE_REP8(DECL)
#undef DECL
    for (int k = 0; k < ds1; ++k) {
      const __m512 c = _mm512_loadu_ps(a.CS + static_cast<size_t>(k) * a.Mp + j);
      const float* A = a.As + k;
#define FMA(r) s##r = _mm512_fmadd_ps(_mm512_set1_ps(A[r * ds1]), c, s##r);
      INSPIRE_REP8(FMA)
#undef FMA
    }
    for (int k = 0; k < dh1; ++k) {
      const __m512 c = _mm512_loadu_ps(a.CH + static_cast<size_t>(k) * a.Mp + j);
      const float* A = a.Ah + k;
#define FMA(r) h##r = _mm512_fmadd_ps(_mm512_set1_ps(A[r * dh1]), c, h##r);
      INSPIRE_REP8(FMA)
#undef FMA
    }
    const int valid = std::min(16, a.M - j);
    const __mmask16 vmask = static_cast<__mmask16>(valid >= 16 ? 0xffff : ((1u << valid) - 1u));
#define SELECT(r)                                                                                   \
  {                                                                                                 \
    const __m512 v = _mm512_mul_ps(_mm512_maskz_max_ps(0xffff, s##r, zero), _mm512_maskz_max_ps(0xffff, h##r, zero));          \
    unsigned m = _mm512_mask_cmp_ps_mask(vmask, v, _mm512_set1_ps(a.heaps[r].threshold()), _CMP_GT_OQ); \
    if (m) {                                                                                        \
      alignas(64) float tmp[16];                                                                    \
      _mm512_store_ps(tmp, v);                                                                      \
      while (m) {                                                                                   \
        const int b = __builtin_ctz(m);                                                             \
        m &= m - 1;                                                                                 \
        if (tmp[b] > a.heaps[r].threshold()) a.heaps[r].push(tmp[b], j + b);                        \
      }                                                                                             \
    }                                                                                               \
  }
    INSPIRE_REP8(SELECT)
#undef SELECT
  }
}

__attribute__((target("avx2,fma"))) void scan_avx2(const ScanArgs& a) {
  const int ds1 = a.ds1, dh1 = a.dh1;
  const __m256 zero = _mm256_setzero_ps();
  for (int j = 0; j < a.Mp; j += 8) {
#define DECL(r) __m256 s##r = zero, h##r = zero;
    INSPIRE_REP4(DECL)
#undef DECL
    for (int k = 0; k < ds1; ++k) {
      const __m256 c = _mm256_loadu_ps(a.CS + static_cast<size_t>(k) * a.Mp + j);
      const float* A = a.As + k;
#define FMA(r) s##r = _mm256_fmadd_ps(_mm256_broadcast_ss(A + r * ds1), c, s##r);
      INSPIRE_REP4(FMA)
#undef FMA
    }
    for (int k = 0; k < dh1; ++k) {
      const __m256 c = _mm256_loadu_ps(a.CH + static_cast<size_t>(k) * a.Mp + j);
      const float* A = a.Ah + k;
#define FMA(r) h##r = _mm256_fmadd_ps(_mm256_broadcast_ss(A + r * dh1), c, h##r);
      INSPIRE_REP4(FMA)
#undef FMA
    }
    const int valid = std::min(8, a.M - j);
    const int vmask = valid >= 8 ? 0xff : ((1 << valid) - 1);
#define SELECT(r)                                                                                   \
  {                                                                                                 \
    const __m256 v = _mm256_mul_ps(_mm256_max_ps(s##r, zero), _mm256_max_ps(h##r, zero));          \
    unsigned m = static_cast<unsigned>(                                                             \
        _mm256_movemask_ps(_mm256_cmp_ps(v, _mm256_set1_ps(a.heaps[r].threshold()), _CMP_GT_OQ)) & vmask); \
    if (m) {                                                                                        \
      alignas(32) float tmp[8];                                                                     \
      _mm256_store_ps(tmp, v);                                                                      \
      while (m) {                                                                                   \
        const int b = __builtin_ctz(m);                                                             \
        m &= m - 1;                                                                                 \
        if (tmp[b] > a.heaps[r].threshold()) a.heaps[r].push(tmp[b], j + b);                        \
      }                                                                                             \
    }                                                                                               \
  }
    INSPIRE_REP4(SELECT)
#undef SELECT
  }
}

struct ScanKernel {
  int rows;  // R
  void (*fn)(const ScanArgs&);
};

ScanKernel pick_scan() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f")) return {8, scan_avx512};
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return {4, scan_avx2};
  return {4, scan_scalar<4>};
}
const ScanKernel kScan = pick_scan();

// Exact best of one model row over a set of query rows; ties to the lowest query index.
inline void best_of(const LocalSignatures& model, int i, const LocalSignatures& query, const int* js, int count,
                    float& best, int& best_j) {
  for (int c = 0; c < count; ++c) {
    const int j = js[c];
    const float v = correspondence(model, i, query, j);
    if (v > best || (v == best && j < best_j)) {
      best = v;
      best_j = j;
    }
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------

CorrespondenceResult correspondence_exact(const LocalSignatures& model, const LocalSignatures& query, int threads) {
  check_compatible(model, query);
  const int N = model.size(), M = query.size();
  CorrespondenceResult r;
  r.score.assign(static_cast<size_t>(N), 0.0f);
  r.best_match.assign(static_cast<size_t>(N), -1);
  if (M == 0) return r;
  // Blocks of query rows that stay in L2 while every model row of a block passes over them.
  constexpr int kQueryBlock = 128;
  parallel_blocks(N, threads, 64, [&](int begin, int end) {
    for (int q0 = 0; q0 < M; q0 += kQueryBlock) {
      const int q1 = std::min(M, q0 + kQueryBlock);
      for (int i = begin; i < end; ++i) {
        float best = r.best_match[static_cast<size_t>(i)] < 0 ? -1.0f : r.score[static_cast<size_t>(i)];
        int bj = r.best_match[static_cast<size_t>(i)] < 0 ? std::numeric_limits<int>::max() : r.best_match[static_cast<size_t>(i)];
        for (int j = q0; j < q1; ++j) {
          const float v = correspondence(model, i, query, j);
          if (v > best) {  // j increases: strict > keeps the lowest index on ties
            best = v;
            bj = j;
          }
        }
        r.score[static_cast<size_t>(i)] = best;
        r.best_match[static_cast<size_t>(i)] = bj;
      }
    }
  });
  return r;
}

struct CorrespondenceIndex::Impl {
  LocalSignatures query;
  CorrespondenceIndexOptions options;
  int M = 0, Mp = 0;
  PartSpace spin, hist;
};

CorrespondenceIndex::CorrespondenceIndex(LocalSignatures query, const CorrespondenceIndexOptions& options)
    : impl_(std::make_unique<Impl>()) {
  if (options.candidates < 1) throw InputError("correspondence index: candidates must be >= 1");
  if (options.spin_dims < 1 || options.hist_dims < 1) throw InputError("correspondence index: dims must be >= 1");
  if (options.threads < 0) throw InputError("correspondence index: threads must be >= 0");
  Impl& m = *impl_;
  m.query = std::move(query);
  m.options = options;
  m.M = m.query.size();
  m.Mp = (m.M + 15) / 16 * 16;
  if (m.M == 0) return;
  m.spin = build_space(m.query, true, options.spin_dims, options.fit_samples, options.seed, m.Mp);
  m.hist = build_space(m.query, false, options.hist_dims, options.fit_samples, options.seed + 1, m.Mp);
}

CorrespondenceIndex::~CorrespondenceIndex() = default;
CorrespondenceIndex::CorrespondenceIndex(CorrespondenceIndex&&) noexcept = default;
CorrespondenceIndex& CorrespondenceIndex::operator=(CorrespondenceIndex&&) noexcept = default;

const LocalSignatures& CorrespondenceIndex::query() const { return impl_->query; }
const CorrespondenceIndexOptions& CorrespondenceIndex::options() const { return impl_->options; }

CorrespondenceResult CorrespondenceIndex::match(const LocalSignatures& model, CorrespondenceStats* stats) const {
  const Impl& m = *impl_;
  check_compatible(model, m.query);
  const int N = model.size();
  CorrespondenceResult res;
  res.score.assign(static_cast<size_t>(N), 0.0f);
  res.best_match.assign(static_cast<size_t>(N), -1);
  if (m.M == 0 || N == 0) return res;

  const int R = kScan.rows;
  const int ds1 = m.spin.dims + 1, dh1 = m.hist.dims + 1;
  const int k = std::min(m.options.candidates, m.M);
  const int groups = (N + R - 1) / R;
  std::atomic<long long> exact_pairs{0};
  double project_ms = 0, scan_ms = 0, rerank_ms = 0;
  std::mutex stats_mu;

  parallel_blocks(groups, m.options.threads, 8, [&](int g0, int g1) {
    std::vector<float> As(static_cast<size_t>(R) * ds1), Ah(static_cast<size_t>(R) * dh1);
    std::vector<float> hv(static_cast<size_t>(R) * k);
    std::vector<int> hi(static_cast<size_t>(R) * k);
    std::vector<TopK> heaps(static_cast<size_t>(R));
    std::vector<std::pair<int, float>> sf;
    double tp = 0, ts = 0, tr = 0;
    long long pairs = 0;
    for (int g = g0; g < g1; ++g) {
      const int r0 = g * R, rn = std::min(R, N - r0);
      auto t0 = Clock::now();
      for (int r = 0; r < R; ++r) {
        if (r < rn) {
          model_coords(model.row(r0 + r), m.spin, sf, As.data() + static_cast<size_t>(r) * ds1);
          model_coords(model.row(r0 + r), m.hist, sf, Ah.data() + static_cast<size_t>(r) * dh1);
        } else {  // padding rows: zero coordinates
          std::fill(As.begin() + static_cast<std::ptrdiff_t>(r) * ds1, As.begin() + static_cast<std::ptrdiff_t>(r + 1) * ds1, 0.0f);
          std::fill(Ah.begin() + static_cast<std::ptrdiff_t>(r) * dh1, Ah.begin() + static_cast<std::ptrdiff_t>(r + 1) * dh1, 0.0f);
        }
        heaps[static_cast<size_t>(r)] = TopK{k, 0, hv.data() + static_cast<size_t>(r) * k, hi.data() + static_cast<size_t>(r) * k};
      }
      auto t1 = Clock::now();
      ScanArgs a{As.data(), Ah.data(), ds1, dh1, m.spin.coords.data(), m.hist.coords.data(), m.M, m.Mp, heaps.data()};
      kScan.fn(a);
      auto t2 = Clock::now();
      for (int r = 0; r < rn; ++r) {
        const TopK& h = heaps[static_cast<size_t>(r)];
        float best = -1.0f;
        int bj = std::numeric_limits<int>::max();
        if (h.size == 0) {  // every approximation was <= 0 (or NaN): fall back to exact
          for (int j = 0; j < m.M; ++j) best_of(model, r0 + r, m.query, &j, 1, best, bj);
          pairs += m.M;
        } else {
          best_of(model, r0 + r, m.query, h.idx, h.size, best, bj);
          pairs += h.size;
        }
        res.score[static_cast<size_t>(r0 + r)] = best;
        res.best_match[static_cast<size_t>(r0 + r)] = bj;
      }
      auto t3 = Clock::now();
      tp += std::chrono::duration<double, std::milli>(t1 - t0).count();
      ts += std::chrono::duration<double, std::milli>(t2 - t1).count();
      tr += std::chrono::duration<double, std::milli>(t3 - t2).count();
    }
    exact_pairs += pairs;
    std::lock_guard<std::mutex> lock(stats_mu);
    project_ms += tp;
    scan_ms += ts;
    rerank_ms += tr;
  });
  if (stats) {
    stats->project_ms = project_ms;
    stats->scan_ms = scan_ms;
    stats->rerank_ms = rerank_ms;
    stats->exact_pairs = exact_pairs.load();
  }
  return res;
}

}  // namespace inspire
