#include "search/correspondence.h"

#include <immintrin.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/task_arena.h>

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <ctime>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <mutex>
#include <random>
#include <utility>
#include <string>

#include "core/error.h"

namespace inspire {

namespace {

// Thread CPU time in ms (the stats are single-core work, unaffected by other processes).
double cpu_now_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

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
// Feature map: per part, sqrt(w_l / W) * psi(count / Q) for every stored value of level l, psi a
// feature map of min(x, y) (FeatureTable), so that <phi_a, phi_b> + w_top / W approximates the
// pyramid match.

struct PartMap {
  std::size_t begin = 0, end = 0;  // range of the part in a signature row
  std::vector<float> scale;        // per stored value (end - begin): sqrt(w / W), 0 on padding
  float top = 0;                   // w_top / W: the implicit 1 x 1 level
};

// Levels beyond the first `levels` (0: all) get scale 0, i.e. are left out of the features.
PartMap part_map(const LocalSignatures& s, bool spin, int levels) {
  PartMap m;
  m.begin = spin ? 0 : s.spin_padded();
  m.end = spin ? s.spin_padded() : s.stride();
  const double W = spin ? s.spin_weight_total() : s.hist_weight_total();
  const double top = spin ? s.spin_weight_top() : s.hist_weight_top();
  m.scale.resize(m.end - m.begin);
  // Values of level l carry weight w_l; the levels are stored finest first, so the level index
  // changes where the weight does.
  int level = 0;
  double dropped = 0;  // weight of the levels left out: counted as fully matched (coarse levels
                       // of similar samples nearly are)
  std::int16_t prev = s.weights()[m.begin];
  for (std::size_t k = m.begin; k < m.end; ++k) {
    const std::int16_t w = s.weights()[k];
    if (w != prev && w != 0) {
      ++level;
      prev = w;
    }
    const bool keep = levels <= 0 || level < levels;
    m.scale[k - m.begin] = keep ? static_cast<float>(std::sqrt(w / W)) : 0.0f;
    if (!keep && w != 0 && (k == m.begin || s.weights()[k - 1] != w)) dropped += w;
  }
  m.top = static_cast<float>((top + dropped) / W);
  return m;
}

// Feature map of one count c (mass x = c / kQuant) of the intersection kernel min(x, y):
//  order 0: sqrt(x) (Hellinger / Bhattacharyya: sqrt(x y) >= min(x, y));
//  order n >= 1: the homogeneous kernel map of Vedaldi & Zisserman 2012 with n frequencies:
//    sqrt(x) * [sqrt(L k(0)), sqrt(2 L k(jL)) cos(jL log x), sqrt(2 L k(jL)) sin(jL log x)], j = 1..n,
//    k(w) = 2 / (pi (1 + 4 w^2)) the spectrum of the intersection kernel's e^{-|l| / 2}.
// sqrt(x) is computed; the cos / sin factors come from a table over log x in 2048 steps (the top
// 7 mantissa bits and the exponent of float(c): the angle is off by at most L / 256 rad). The
// table is 32 KB at order 2 and stays in L1, where one over every count (640 KB) missed cache on
// most look-ups (it made the projection 3x slower).
struct FeatureTable {
  static constexpr int kBuckets = 2048;
  int order = 0;
  float period = 0;
  float a0 = 1;           // sqrt(L k(0)) (1 for order 0)
  std::vector<float> ang; // kBuckets x 2 order: a_j cos, a_j sin at the bucket's centre
  int width() const { return 2 * order + 1; }
  static int bucket(std::uint16_t c) {
    const float f = static_cast<float>(c);
    std::uint32_t bits;
    std::memcpy(&bits, &f, 4);
    const int b = static_cast<int>(bits >> 16) - (127 << 7);  // c >= 1: exponent >= 127
    return std::clamp(b, 0, kBuckets - 1);
  }
  // Writes width() values for a count c >= 1.
  void feature(std::uint16_t c, float* out) const {
    const float sx = std::sqrt(static_cast<float>(c) * (1.0f / LocalSignatures::kQuant));
    out[0] = a0 * sx;
    if (order == 0) return;
    const float* t = ang.data() + static_cast<size_t>(bucket(c)) * (2 * order);
    for (int j = 0; j < 2 * order; ++j) out[1 + j] = sx * t[j];
  }
};

FeatureTable make_feature_table(int order, float period) {
  FeatureTable t;
  t.order = order;
  t.period = period;
  const double L = period, pi = 3.14159265358979323846;
  auto spectrum = [&](double w) { return 2.0 / (pi * (1.0 + 4.0 * w * w)); };
  if (order == 0) return t;
  t.a0 = static_cast<float>(std::sqrt(L * spectrum(0)));
  t.ang.assign(static_cast<size_t>(FeatureTable::kBuckets) * 2 * order, 0.0f);
  for (int b = 0; b < FeatureTable::kBuckets; ++b) {
    // Bucket b holds floats with exponent e = b / 128 and mantissa (b % 128 + [0, 1)) / 128.
    const double c = std::ldexp(1.0 + (b % 128 + 0.5) / 128.0, b / 128);
    const double lx = std::log(c / LocalSignatures::kQuant);
    for (int j = 1; j <= order; ++j) {
      const double a = std::sqrt(2 * L * spectrum(j * L));
      t.ang[static_cast<size_t>(b) * 2 * order + 2 * (j - 1)] = static_cast<float>(a * std::cos(j * L * lx));
      t.ang[static_cast<size_t>(b) * 2 * order + 2 * (j - 1) + 1] = static_cast<float>(a * std::sin(j * L * lx));
    }
  }
  return t;
}

// The principal subspace of one part's features over the query, and the query's coordinates.
struct PartSpace {
  PartMap map;
  const FeatureTable* table = nullptr;
  std::vector<int> active;     // per stored value of the part: first feature index in the active dims, or -1
  std::vector<std::uint32_t> active_bits;  // bit k % 32 of word k / 32: active[k] >= 0
  int dims = 0;                // d (components kept)
  int active_dims = 0;         // D
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> U;  // D x d, orthonormal columns
  int dpad = 0;                // row stride of Uext: d + 1 rounded up to a multiple of 16
  std::vector<float> Uext;     // D x dpad row-major: [U | mu | 0]; a library feature times it
                               // gives [U^T phi, phi . mu] in one sparse product
  std::vector<std::uint16_t> Ubf;  // Uext in bfloat16 for the AVX-512 BF16 projection: per active
                                   // value, (W + 1) / 2 rows of dpad pairs (features 2p, 2p + 1)
  Eigen::VectorXf mu;          // D: mean query feature
  Eigen::VectorXf Umu;         // d: U^T mu
  std::vector<float> coords;   // (d + 1) x Mp row-major: U^T (phi_q - mu), then a row of ones
};

// Sparse feature of one row's part: (active index, value) pairs.
void sparse_feature(const std::uint16_t* row, const PartSpace& ps, std::vector<std::pair<int, float>>& out) {
  out.clear();
  const int w = ps.table->width();
  const std::uint16_t* p = row + ps.map.begin;
  const std::size_t n = ps.map.end - ps.map.begin;
  for (std::size_t k = 0; k < n; ++k) {
    if (p[k] == 0) continue;
    const int a = ps.active[k];
    if (a < 0) continue;
    const float sc = ps.map.scale[k];
    float f[8];
    ps.table->feature(p[k], f);
    for (int t = 0; t < w; ++t) out.emplace_back(a + t, sc * f[t]);
  }
}

// float -> bfloat16, round to nearest even (no NaNs here).
inline std::uint16_t to_bf16(float x) {
  std::uint32_t b;
  std::memcpy(&b, &x, 4);
  b += 0x7fffu + ((b >> 16) & 1u);
  return static_cast<std::uint16_t>(b >> 16);
}

// Orthonormal basis of the columns of Y (thin QR).
Eigen::MatrixXf orthonormalize(const Eigen::MatrixXf& Y) {
  Eigen::HouseholderQR<Eigen::MatrixXf> qr(Y);
  return qr.householderQ() * Eigen::MatrixXf::Identity(Y.rows(), Y.cols());
}

// The query's mean feature over the part's active dims (ps.map, ps.active, ps.table set).
Eigen::VectorXf query_mean(const PartSpace& ps, const LocalSignatures& q) {
  std::vector<std::pair<int, float>> sf;
  Eigen::VectorXf mu = Eigen::VectorXf::Zero(std::max(ps.active_dims, 1));
  for (int i = 0; i < q.size(); ++i) {
    sparse_feature(q.row(i), ps, sf);
    for (auto [a, v] : sf) mu[a] += v;
  }
  if (q.size() > 0) mu /= static_cast<float>(q.size());
  return mu;
}

void place_query(PartSpace& ps, const LocalSignatures& q, int Mp);

// Runs the spin part's and the SDF-distance part's work, at once unless the build has one thread
// (the parts' subspaces are independent; the spin part is about 3/4 of the work).
template <class Spin, class Hist>
void both_parts(const CorrespondenceIndexOptions& o, const Spin& spin, const Hist& hist) {
  if ((o.build_threads < 0 ? o.threads : o.build_threads) == 1) {
    spin();
    hist();
  } else {
    tbb::parallel_invoke(spin, hist);
  }
}

PartSpace build_space(const LocalSignatures& q, bool spin, const FeatureTable& table, int levels, int want_dims,
                      int fit_samples, std::uint64_t seed, int Mp) {
  PartSpace ps;
  ps.map = part_map(q, spin, levels);
  ps.table = &table;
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
    if (used[k] && ps.map.scale[k] > 0) {
      ps.active[k] = D;
      D += table.width();
    }
  ps.active_dims = D;
  ps.active_bits.assign((n + 31) / 32, 0u);
  for (std::size_t k = 0; k < n; ++k)
    if (ps.active[k] >= 0) ps.active_bits[k / 32] |= 1u << (k % 32);
  const int d = std::max(1, std::min(want_dims, std::max(1, std::min(D, M))));
  ps.dims = d;

  // Dense features of the fitting subset, and the mean over all samples.
  std::vector<std::pair<int, float>> sf;
  ps.mu = query_mean(ps, q);
  std::vector<int> fit(static_cast<size_t>(M));
  for (int i = 0; i < M; ++i) fit[static_cast<size_t>(i)] = i;
  if (fit_samples > 0 && fit_samples < M) {
    std::mt19937_64 rng(seed);
    std::shuffle(fit.begin(), fit.end(), rng);
    fit.resize(static_cast<size_t>(fit_samples));
    std::sort(fit.begin(), fit.end());
  }
  // The fitting rows' features, sparse (compressed rows) and not centred: the centred products
  // are X Y = Xs Y - 1 (mu^T Y) and X^T Z = Xs^T Z - mu (1^T Z). Fitting all 3000 query samples
  // took 550 ms per query with a dense centred X, 300 ms so (see fit_samples).
  const int nf = static_cast<int>(fit.size());
  std::vector<int> xs_begin(static_cast<size_t>(nf) + 1, 0), xs_col;
  std::vector<float> xs_val;
  for (int r = 0; r < nf; ++r) {
    sparse_feature(q.row(fit[static_cast<size_t>(r)]), ps, sf);
    for (auto [a, v] : sf) {
      xs_col.push_back(a);
      xs_val.push_back(v);
    }
    xs_begin[static_cast<size_t>(r) + 1] = static_cast<int>(xs_col.size());
  }
  using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  auto times = [&](const Eigen::MatrixXf& Yc) -> Eigen::MatrixXf {  // X Y
    const RowMat Y = Yc;
    RowMat r = RowMat::Zero(std::max(nf, 1), Y.cols());
    for (int i = 0; i < nf; ++i)
      for (int e = xs_begin[static_cast<size_t>(i)]; e < xs_begin[static_cast<size_t>(i) + 1]; ++e)
        r.row(i) += xs_val[static_cast<size_t>(e)] * Y.row(xs_col[static_cast<size_t>(e)]);
    if (nf > 0) r.rowwise() -= ps.mu.transpose() * Yc;
    return r;
  };
  auto times_t = [&](const Eigen::MatrixXf& Zc) -> Eigen::MatrixXf {  // X^T Z
    const RowMat Z = Zc;
    RowMat r = RowMat::Zero(std::max(D, 1), Z.cols());
    for (int i = 0; i < nf; ++i)
      for (int e = xs_begin[static_cast<size_t>(i)]; e < xs_begin[static_cast<size_t>(i) + 1]; ++e)
        r.row(xs_col[static_cast<size_t>(e)]) += xs_val[static_cast<size_t>(e)] * Z.row(i);
    if (nf > 0) r -= ps.mu * Zc.colwise().sum();
    return r;
  };

  // Randomized subspace iteration (Halko, Martinsson & Tropp 2011) on C = X^T X.
  const int l = std::min(std::max(D, 1), d + 8);
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ull);
  std::normal_distribution<float> g(0.0f, 1.0f);
  Eigen::MatrixXf Y(std::max(D, 1), l);
  for (int c = 0; c < l; ++c)
    for (int r = 0; r < Y.rows(); ++r) Y(r, c) = g(rng);
  for (int it = 0; it < 3; ++it) {
    Y = orthonormalize(Y);
    Y = times_t(times(Y));
  }
  const Eigen::MatrixXf Qb = orthonormalize(Y);
  const Eigen::MatrixXf XQ = times(Qb);
  const Eigen::MatrixXf B = XQ.transpose() * XQ;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXf> es(B);
  // Eigenvalues ascending: take the last d.
  ps.U = Qb * es.eigenvectors().rightCols(d);
  place_query(ps, q, Mp);
  return ps;
}

// What follows from the subspace U and the mean mu: the projection tables and the query's
// coordinates (for build_space, and for a query placed in another query's subspaces).
void place_query(PartSpace& ps, const LocalSignatures& q, int Mp) {
  const int D = ps.active_dims, d = ps.dims, M = q.size();
  const FeatureTable& table = *ps.table;
  std::vector<std::pair<int, float>> sf;
  ps.Umu = ps.U.transpose() * ps.mu;
  ps.dpad = (d + 1 + 15) / 16 * 16;
  ps.Uext.assign(static_cast<size_t>(std::max(D, 1)) * ps.dpad, 0.0f);
  for (int a = 0; a < D; ++a) {
    for (int k = 0; k < d; ++k) ps.Uext[static_cast<size_t>(a) * ps.dpad + k] = ps.U(a, k);
    ps.Uext[static_cast<size_t>(a) * ps.dpad + d] = ps.mu[a];
  }

  {
    const int W = table.width(), P = (W + 1) / 2, values = D / W;
    ps.Ubf.assign(static_cast<size_t>(std::max(values, 1)) * P * ps.dpad * 2, 0);
    for (int v = 0; v < values; ++v)
      for (int t = 0; t < W; ++t)
        for (int k = 0; k < ps.dpad; ++k)
          ps.Ubf[((static_cast<size_t>(v) * P + t / 2) * ps.dpad + k) * 2 + t % 2] =
              to_bf16(ps.Uext[static_cast<size_t>(v * W + t) * ps.dpad + k]);
  }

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
}

// A locality order of the query samples in signature space: recursive median splits on the
// widest of the first few spin coordinates (k-d tree leaves of at most 16 samples). With the
// query stored in this order, the candidates of one library sample fall into a few contiguous
// blocks, so the exact re-rank reads each block once from cache for many pairs.
template <class Coord>
std::vector<int> locality_order(int M, int dims, const Coord& coord) {
  std::vector<int> order(static_cast<size_t>(M));
  for (int j = 0; j < M; ++j) order[static_cast<size_t>(j)] = j;
  dims = std::min(dims, 6);
  std::vector<std::pair<int, int>> stack = {{0, M}};
  while (!stack.empty()) {
    const auto [lo, hi] = stack.back();
    stack.pop_back();
    if (hi - lo <= 16) continue;
    int best_k = 0;
    float best_spread = -1;
    for (int k = 0; k < dims; ++k) {
      float mn = std::numeric_limits<float>::infinity(), mx = -mn;
      for (int t = lo; t < hi; ++t) {
        const float v = coord(order[static_cast<size_t>(t)], k);
        mn = std::min(mn, v);
        mx = std::max(mx, v);
      }
      if (mx - mn > best_spread) {
        best_spread = mx - mn;
        best_k = k;
      }
    }
    const int mid = lo + (hi - lo) / 2;
    std::nth_element(order.begin() + lo, order.begin() + mid, order.begin() + hi,
                     [&](int x, int y) { return coord(x, best_k) < coord(y, best_k); });
    stack.emplace_back(lo, mid);
    stack.emplace_back(mid, hi);
  }
  return order;
}

// Reorders the query columns of a part: new column t holds old column order[t].
void permute_columns(PartSpace& ps, const std::vector<int>& order, int Mp) {
  std::vector<float> c(ps.coords.size(), 0.0f);
  for (int k = 0; k <= ps.dims; ++k)
    for (size_t t = 0; t < order.size(); ++t)
      c[static_cast<size_t>(k) * Mp + t] = ps.coords[static_cast<size_t>(k) * Mp + static_cast<size_t>(order[t])];
  ps.coords.swap(c);
}

// Library row coordinates: out[0, d] = [U^T phi_p, phi_p . mu + top] (d + 1 floats), the sparse
// feature of the row times Uext, accumulated in registers (V vectors of the target's width).
__attribute__((target("avx512f"), always_inline)) inline __m512 fma512(float a, const float* x, __m512 acc) {
  return _mm512_fmadd_ps(_mm512_set1_ps(a), _mm512_loadu_ps(x), acc);
}
__attribute__((target("avx2,fma"), always_inline)) inline __m256 fma256(float a, const float* x, __m256 acc) {
  return _mm256_fmadd_ps(_mm256_set1_ps(a), _mm256_loadu_ps(x), acc);
}

// The non-zero stored values of a row are found 32 (AVX-512) or 16 (AVX2) at a time with a
// vector compare and visited through the set bits (a branch per value would mispredict on
// these ~10%-dense rows); the feature's 2 ORDER + 1 values are formed in registers and
// alternate between two accumulator sets to hide the FMA latency.
template <int V, int ORDER>
__attribute__((target("avx512f,avx512bw"))) void model_coords_avx512(const std::uint16_t* row, const PartSpace& ps,
                                                                     float* out) {
  constexpr int W = 2 * ORDER + 1;
  __m512 acc0[V], acc1[V];
#pragma GCC unroll 8
  for (int v = 0; v < V; ++v) acc0[v] = acc1[v] = _mm512_setzero_ps();
  const int dp = ps.dpad;
  const FeatureTable& ft = *ps.table;
  const std::uint16_t* p = row + ps.map.begin;
  const int n = static_cast<int>(ps.map.end - ps.map.begin);  // a multiple of 32
  for (int k0 = 0; k0 < n; k0 += 32) {
    std::uint32_t m = _mm512_test_epi16_mask(_mm512_loadu_si512(p + k0), _mm512_set1_epi16(-1)) &
                      ps.active_bits[static_cast<size_t>(k0 / 32)];
    while (m) {
      const int k = k0 + __builtin_ctz(m);
      m &= m - 1;
      const std::uint16_t c = p[k];
      const float sx = ps.map.scale[static_cast<size_t>(k)] * std::sqrt(static_cast<float>(c) * (1.0f / LocalSignatures::kQuant));
      const float* ang = ORDER ? ft.ang.data() + static_cast<size_t>(FeatureTable::bucket(c)) * (2 * ORDER) : nullptr;
      const float* u = ps.Uext.data() + static_cast<size_t>(ps.active[static_cast<size_t>(k)]) * dp;
      // Feature value t (compile-time unrolled), into accumulator set t % 2.
      auto step = [&](auto tc) __attribute__((target("avx512f,avx512bw"), always_inline)) {
        constexpr int t = decltype(tc)::value;
        const float f = t == 0 ? ft.a0 * sx : sx * ang[t - 1];
        const float* ut = u + t * dp;
#pragma GCC unroll 8
        for (int v = 0; v < V; ++v) {
          if constexpr (t % 2 == 0) {
            acc0[v] = fma512(f, ut + 16 * v, acc0[v]);
          } else {
            acc1[v] = fma512(f, ut + 16 * v, acc1[v]);
          }
        }
      };
      [&]<int... T>(std::integer_sequence<int, T...>) __attribute__((target("avx512f,avx512bw"), always_inline)) {
        (step(std::integral_constant<int, T>{}), ...);
      }(std::make_integer_sequence<int, W>{});
    }
  }
  alignas(64) float tmp[16 * V];
#pragma GCC unroll 8
  for (int v = 0; v < V; ++v) _mm512_store_ps(tmp + 16 * v, _mm512_add_ps(acc0[v], acc1[v]));
  for (int k = 0; k <= ps.dims; ++k) out[k] = tmp[k];
  out[ps.dims] += ps.map.top;
}

template <int V, int ORDER>
__attribute__((target("avx2,fma,bmi"))) void model_coords_avx2(const std::uint16_t* row, const PartSpace& ps, float* out) {
  constexpr int W = 2 * ORDER + 1;
  __m256 acc0[V], acc1[V];
#pragma GCC unroll 8
  for (int v = 0; v < V; ++v) acc0[v] = acc1[v] = _mm256_setzero_ps();
  const int dp = ps.dpad;
  const FeatureTable& ft = *ps.table;
  const std::uint16_t* p = row + ps.map.begin;
  const int n = static_cast<int>(ps.map.end - ps.map.begin);  // a multiple of 32
  for (int k0 = 0; k0 < n; k0 += 16) {
    const __m256i x = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + k0));
    // Two mask bits per 16-bit value; keep the low one of each pair.
    std::uint32_t m = ~static_cast<std::uint32_t>(_mm256_movemask_epi8(_mm256_cmpeq_epi16(x, _mm256_setzero_si256()))) & 0x55555555u;
    const std::uint32_t act = (ps.active_bits[static_cast<size_t>(k0 / 32)] >> (k0 % 32)) & 0xffffu;
    while (m) {
      const int b = __builtin_ctz(m) / 2;
      m &= m - 1;
      if (!((act >> b) & 1u)) continue;
      const int k = k0 + b;
      const std::uint16_t c = p[k];
      const float sx = ps.map.scale[static_cast<size_t>(k)] * std::sqrt(static_cast<float>(c) * (1.0f / LocalSignatures::kQuant));
      const float* ang = ORDER ? ft.ang.data() + static_cast<size_t>(FeatureTable::bucket(c)) * (2 * ORDER) : nullptr;
      const float* u = ps.Uext.data() + static_cast<size_t>(ps.active[static_cast<size_t>(k)]) * dp;
      auto step = [&](auto tc) __attribute__((target("avx2,fma,bmi"), always_inline)) {
        constexpr int t = decltype(tc)::value;
        const float f = t == 0 ? ft.a0 * sx : sx * ang[t - 1];
        const float* ut = u + t * dp;
#pragma GCC unroll 8
        for (int v = 0; v < V; ++v) {
          if constexpr (t % 2 == 0) {
            acc0[v] = fma256(f, ut + 8 * v, acc0[v]);
          } else {
            acc1[v] = fma256(f, ut + 8 * v, acc1[v]);
          }
        }
      };
      [&]<int... T>(std::integer_sequence<int, T...>) __attribute__((target("avx2,fma,bmi"), always_inline)) {
        (step(std::integral_constant<int, T>{}), ...);
      }(std::make_integer_sequence<int, W>{});
    }
  }
  alignas(32) float tmp[8 * V];
#pragma GCC unroll 8
  for (int v = 0; v < V; ++v) _mm256_store_ps(tmp + 8 * v, _mm256_add_ps(acc0[v], acc1[v]));
  for (int k = 0; k <= ps.dims; ++k) out[k] = tmp[k];
  out[ps.dims] += ps.map.top;
}

void model_coords_scalar(const std::uint16_t* row, const PartSpace& ps, float* out) {
  const int w = ps.table->width(), dp = ps.dpad, d1 = ps.dims + 1;
  std::fill(out, out + d1, 0.0f);
  const std::uint16_t* p = row + ps.map.begin;
  const int n = static_cast<int>(ps.map.end - ps.map.begin);
  for (int k = 0; k < n; ++k) {
    if (p[k] == 0 || ps.active[static_cast<size_t>(k)] < 0) continue;
    const float sc = ps.map.scale[static_cast<size_t>(k)];
    float f[8];
    ps.table->feature(p[k], f);
    const float* u = ps.Uext.data() + static_cast<size_t>(ps.active[static_cast<size_t>(k)]) * dp;
    for (int t = 0; t < w; ++t, u += dp) {
      const float c = sc * f[t];
      for (int j = 0; j < d1; ++j) out[j] += c * u[j];
    }
  }
  out[ps.dims] += ps.map.top;
}

enum class Isa { kScalar, kAvx2, kAvx512 };
Isa detect_isa() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw")) return Isa::kAvx512;
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi")) return Isa::kAvx2;
  return Isa::kScalar;
}
const Isa kIsa = detect_isa();

// The same product with AVX-512 BF16: two feature values per dot-product lane (vdpbf16ps),
// half the instructions of the float form; bfloat16 keeps 8 bits of mantissa, finer than the
// 8-bit coordinates the scan uses next.
template <int V, int ORDER>
__attribute__((target("avx512f,avx512bw,avx512bf16"))) void model_coords_bf16(const std::uint16_t* row, const PartSpace& ps,
                                                                               float* out) {
  constexpr int W = 2 * ORDER + 1, P = (W + 1) / 2;
  __m512 acc0[V], acc1[V];
#pragma GCC unroll 8
  for (int v = 0; v < V; ++v) acc0[v] = acc1[v] = _mm512_setzero_ps();
  const int dp = ps.dpad;
  const FeatureTable& ft = *ps.table;
  const std::uint16_t* p = row + ps.map.begin;
  const int n = static_cast<int>(ps.map.end - ps.map.begin);  // a multiple of 32
  for (int k0 = 0; k0 < n; k0 += 32) {
    std::uint32_t m = _mm512_test_epi16_mask(_mm512_loadu_si512(p + k0), _mm512_set1_epi16(-1)) &
                      ps.active_bits[static_cast<size_t>(k0 / 32)];
    while (m) {
      const int k = k0 + __builtin_ctz(m);
      m &= m - 1;
      const std::uint16_t c = p[k];
      const float sx = ps.map.scale[static_cast<size_t>(k)] * std::sqrt(static_cast<float>(c) * (1.0f / LocalSignatures::kQuant));
      float f[2 * P];
      f[0] = ft.a0 * sx;
      if constexpr (ORDER > 0) {
        const float* ang = ft.ang.data() + static_cast<size_t>(FeatureTable::bucket(c)) * (2 * ORDER);
        for (int t = 1; t < W; ++t) f[t] = sx * ang[t - 1];
      }
      if constexpr (W % 2 == 1) f[W] = 0.0f;
      const std::uint16_t* u = ps.Ubf.data() + static_cast<size_t>(ps.active[static_cast<size_t>(k)] / W) * P * dp * 2;
      auto step = [&](auto pc) __attribute__((target("avx512f,avx512bw,avx512bf16"), always_inline)) {
        constexpr int q = decltype(pc)::value;
        const std::uint32_t pair = static_cast<std::uint32_t>(to_bf16(f[2 * q])) | (static_cast<std::uint32_t>(to_bf16(f[2 * q + 1])) << 16);
        const __m512bh bc = (__m512bh)_mm512_set1_epi32(static_cast<int>(pair));
        const std::uint16_t* uq = u + static_cast<size_t>(q) * dp * 2;
#pragma GCC unroll 8
        for (int v = 0; v < V; ++v) {
          const __m512bh w = (__m512bh)_mm512_loadu_si512(uq + 32 * v);
          if constexpr (q % 2 == 0) {
            acc0[v] = _mm512_dpbf16_ps(acc0[v], bc, w);
          } else {
            acc1[v] = _mm512_dpbf16_ps(acc1[v], bc, w);
          }
        }
      };
      [&]<int... Q>(std::integer_sequence<int, Q...>) __attribute__((target("avx512f,avx512bw,avx512bf16"), always_inline)) {
        (step(std::integral_constant<int, Q>{}), ...);
      }(std::make_integer_sequence<int, P>{});
    }
  }
  alignas(64) float tmp[16 * V];
#pragma GCC unroll 8
  for (int v = 0; v < V; ++v) _mm512_store_ps(tmp + 16 * v, _mm512_add_ps(acc0[v], acc1[v]));
  for (int k = 0; k <= ps.dims; ++k) out[k] = tmp[k];
  out[ps.dims] += ps.map.top;
}

bool has_bf16() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512bf16") && __builtin_cpu_supports("avx512bw");
}
const bool kHasBf16 = has_bf16();

template <int ORDER>
bool model_coords_simd(Isa isa, bool bf16, const std::uint16_t* row, const PartSpace& ps, float* out) {
  if (isa == Isa::kAvx512 && bf16) {
    switch (ps.dpad / 16) {
      case 1: model_coords_bf16<1, ORDER>(row, ps, out); return true;
      case 2: model_coords_bf16<2, ORDER>(row, ps, out); return true;
      case 3: model_coords_bf16<3, ORDER>(row, ps, out); return true;
      case 4: model_coords_bf16<4, ORDER>(row, ps, out); return true;
      default: break;
    }
  }
  if (isa == Isa::kAvx512) {
    switch (ps.dpad / 16) {
      case 1: model_coords_avx512<1, ORDER>(row, ps, out); return true;
      case 2: model_coords_avx512<2, ORDER>(row, ps, out); return true;
      case 3: model_coords_avx512<3, ORDER>(row, ps, out); return true;
      case 4: model_coords_avx512<4, ORDER>(row, ps, out); return true;
      default: return false;
    }
  }
  if (isa == Isa::kAvx2) {
    switch (ps.dpad / 16) {
      case 1: model_coords_avx2<2, ORDER>(row, ps, out); return true;
      case 2: model_coords_avx2<4, ORDER>(row, ps, out); return true;
      case 3: model_coords_avx2<6, ORDER>(row, ps, out); return true;
      case 4: model_coords_avx2<8, ORDER>(row, ps, out); return true;
      default: return false;
    }
  }
  return false;
}

// Library row coordinates (see above); the scalar form for dims above 63 or without AVX2.
void model_coords(Isa isa, bool bf16, const std::uint16_t* row, const PartSpace& ps, float* out) {
  bool done = false;
  switch (ps.table->order) {
    case 0: done = model_coords_simd<0>(isa, bf16, row, ps, out); break;
    case 1: done = model_coords_simd<1>(isa, bf16, row, ps, out); break;
    case 2: done = model_coords_simd<2>(isa, bf16, row, ps, out); break;
    case 3: done = model_coords_simd<3>(isa, bf16, row, ps, out); break;
    default: break;
  }
  if (!done) model_coords_scalar(row, ps, out);
}

// ---------------------------------------------------------------------------------------------
// Top-k of one row: values above a threshold are appended to a buffer of 4k; a full buffer is
// cut back to its k best (nth_element) and the threshold rises to the k-th value. Cheaper than
// a heap when most insertions happen early.

struct TopK {
  int k = 0, cap = 0, size = 0;
  float thr = -std::numeric_limits<float>::infinity();
  std::uint64_t* buf = nullptr;  // cap keys: value bits << 32 | index (values are >= 0, so the
                                 // integer order of the keys is the order of the values)
  float threshold() const { return thr; }
  static std::uint64_t key(float v, int i) {
    std::uint32_t bits;
    std::memcpy(&bits, &v, 4);
    return (static_cast<std::uint64_t>(bits) << 32) | static_cast<std::uint32_t>(i);
  }
  static float value(std::uint64_t key) {
    const auto bits = static_cast<std::uint32_t>(key >> 32);
    float v;
    std::memcpy(&v, &bits, 4);
    return v;
  }
  static int index(std::uint64_t key) { return static_cast<int>(key & 0xffffffffu); }
  void push(float v, int i) {
    buf[size++] = key(v, i);
    if (size == cap) cut();
  }
  void cut() {
    if (size <= k) return;
    std::nth_element(buf, buf + (k - 1), buf + size, std::greater<std::uint64_t>());
    size = k;
    thr = value(buf[k - 1]);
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
        if (tmp[b] > a.heaps[r].thr) a.heaps[r].push(tmp[b], j + b);                                \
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
        if (tmp[b] > a.heaps[r].thr) a.heaps[r].push(tmp[b], j + b);                                \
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

ScanKernel scan_kernel(Isa isa) {
  if (isa == Isa::kAvx512) return {8, scan_avx512};
  if (isa == Isa::kAvx2) return {4, scan_avx2};
  return {4, scan_scalar<4>};
}

// The best 16 or 32 of a row in AVX-512 registers: values sorted descending (padded with
// -inf), their indices alongside. An insertion is a handful of register operations.
struct alignas(64) TopSimd {
  float val[32];
  int idx[32];
  void clear() {
    for (int l = 0; l < 32; ++l) {
      val[l] = -std::numeric_limits<float>::infinity();
      idx[l] = -1;
    }
  }
};

// Inserts into lanes [0, 16) of (V, I) at the first lane holding a smaller value (mask lt, a
// suffix); returns the lane that fell off through (out_v, out_i).
__attribute__((target("avx512f"), always_inline)) inline void insert16(__m512& V, __m512i& I, __mmask16 lt, float v, int i) {
  const __m512i prev = _mm512_set_epi32(14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0, 0);
  __m512 nV = _mm512_mask_permutexvar_ps(V, lt, prev, V);  // lanes in the suffix take their predecessor
  __m512i nI = _mm512_mask_permutexvar_epi32(I, lt, prev, I);
  const __mmask16 at = static_cast<__mmask16>(lt & (~lt + 1u));  // first lane of the suffix
  V = _mm512_mask_mov_ps(nV, at, _mm512_set1_ps(v));
  I = _mm512_mask_mov_epi32(nI, at, _mm512_set1_epi32(i));
}

template <bool kTwo>
__attribute__((target("avx512f"), always_inline)) inline void top_insert(TopSimd& t, float v, int i) {
  __m512 V0 = _mm512_load_ps(t.val);
  __m512i I0 = _mm512_load_si512(t.idx);
  const __mmask16 lt0 = _mm512_cmp_ps_mask(V0, _mm512_set1_ps(v), _CMP_LT_OQ);
  if (!kTwo) {
    if (!lt0) return;
    insert16(V0, I0, lt0, v, i);
    _mm512_store_ps(t.val, V0);
    _mm512_store_si512(t.idx, I0);
    return;
  }
  __m512 V1 = _mm512_load_ps(t.val + 16);
  __m512i I1 = _mm512_load_si512(t.idx + 16);
  if (lt0) {
    // Lane 15 of the first register moves to lane 0 of the second, which shifts by one.
    const __m512i carry = _mm512_set_epi32(30, 29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 19, 18, 17, 16, 15);
    V1 = _mm512_permutex2var_ps(V0, carry, V1);
    I1 = _mm512_permutex2var_epi32(I0, carry, I1);
    insert16(V0, I0, lt0, v, i);
    _mm512_store_ps(t.val, V0);
    _mm512_store_si512(t.idx, I0);
  } else {
    const __mmask16 lt1 = _mm512_cmp_ps_mask(V1, _mm512_set1_ps(v), _CMP_LT_OQ);
    if (!lt1) return;
    insert16(V1, I1, lt1, v, i);
  }
  _mm512_store_ps(t.val + 16, V1);
  _mm512_store_si512(t.idx + 16, I1);
}

// ---------------------------------------------------------------------------------------------
// 8-bit scan (AVX-512 VNNI): the PCA coordinates of both sides quantized to 8 bits (query: one
// scale per column, library: one per row), 4 dimensions per dpbusd lane; the mean term
// (phi_p . mu + top) stays in float. Four times the products per instruction of the float scan.

struct Int8Part {
  int groups = 0;                   // G = ceil(d / 4)
  std::vector<std::int8_t> codes;   // G x Mp x 4: column j's dims 4g..4g+3 contiguous
  std::vector<float> scale;         // Mp: column scales
  std::vector<std::int32_t> corr;   // Mp: 128 * sum of the column's codes (offset of unsigned codes)
};

Int8Part make_int8_part(const PartSpace& ps, int M, int Mp) {
  Int8Part q;
  const int d = ps.dims;
  q.groups = (d + 3) / 4;
  q.codes.assign(static_cast<size_t>(q.groups) * Mp * 4, 0);
  q.scale.assign(static_cast<size_t>(Mp), 0.0f);
  q.corr.assign(static_cast<size_t>(Mp), 0);
  for (int j = 0; j < M; ++j) {
    float mx = 0;
    for (int k = 0; k < d; ++k) mx = std::max(mx, std::abs(ps.coords[static_cast<size_t>(k) * Mp + j]));
    const float sc = mx > 0 ? mx / 127.0f : 1.0f;
    q.scale[static_cast<size_t>(j)] = sc;
    std::int32_t sum = 0;
    for (int k = 0; k < d; ++k) {
      const float v = ps.coords[static_cast<size_t>(k) * Mp + j] / sc;
      const auto c = static_cast<std::int8_t>(std::clamp(std::lround(v), -127l, 127l));
      q.codes[(static_cast<size_t>(k / 4) * Mp + j) * 4 + static_cast<size_t>(k % 4)] = c;
      sum += c;
    }
    q.corr[static_cast<size_t>(j)] = 128 * sum;
  }
  return q;
}

// One library row's part: codes (G words of 4 unsigned bytes, value + 128), scale, mean term.
void quantize_row(const float* coords, int d, int groups, std::uint32_t* codes, float& scale, float& mean) {
  float mx = 0;
  for (int k = 0; k < d; ++k) mx = std::max(mx, std::abs(coords[k]));
  scale = mx > 0 ? mx / 127.0f : 1.0f;
  const float inv = 1.0f / scale;
  mean = coords[d];
  for (int g = 0; g < groups; ++g) {
    std::uint32_t w = 0;
    for (int t = 0; t < 4; ++t) {
      const int k = 4 * g + t;
      const float x = k < d ? std::clamp(coords[k] * inv, -127.0f, 127.0f) : 0.0f;
      const int c = static_cast<int>(x + (x >= 0 ? 0.5f : -0.5f)) + 128;  // round half away from zero
      w |= static_cast<std::uint32_t>(c) << (8 * t);
    }
    codes[g] = w;
  }
}

struct ScanArgs8 {
  const std::uint32_t* As;  // R x Gs
  const std::uint32_t* Ah;  // R x Gh
  const float* ts;          // R row scales (spin)
  const float* th;          // R (hist)
  const float* ms;          // R mean terms (spin)
  const float* mh;          // R (hist)
  const Int8Part* qs;
  const Int8Part* qh;
  int M, Mp;
  TopK* heaps;   // R (used when kTopMode is 0)
  TopSimd* tops; // R (used when kTopMode is 1: k <= 16, or 2: k <= 32)
  int k;         // candidates
};

template <int kTopMode, int R>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) void scan_vnni(const ScanArgs8& a) {
  const int Gs = a.qs->groups, Gh = a.qh->groups;
  const __m512 zero = _mm512_setzero_ps();
  const std::int8_t* CS = a.qs->codes.data();
  const std::int8_t* CH = a.qh->codes.data();
  for (int j = 0; j < a.Mp; j += 16) {
    // The accumulators start at minus the columns' offset correction (unsigned library codes).
    const __m512i cs = _mm512_sub_epi32(_mm512_setzero_si512(), _mm512_loadu_si512(a.qs->corr.data() + j));
    const __m512i ch = _mm512_sub_epi32(_mm512_setzero_si512(), _mm512_loadu_si512(a.qh->corr.data() + j));
    __m512i sa[R], ha[R];
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      sa[r] = cs;
      ha[r] = ch;
    }
    for (int g = 0; g < Gs; ++g) {
      const __m512i c = _mm512_loadu_si512(CS + (static_cast<size_t>(g) * a.Mp + j) * 4);
#pragma GCC unroll 8
      for (int r = 0; r < R; ++r) sa[r] = _mm512_dpbusd_epi32(sa[r], _mm512_set1_epi32(static_cast<int>(a.As[r * Gs + g])), c);
    }
    for (int g = 0; g < Gh; ++g) {
      const __m512i c = _mm512_loadu_si512(CH + (static_cast<size_t>(g) * a.Mp + j) * 4);
#pragma GCC unroll 8
      for (int r = 0; r < R; ++r) ha[r] = _mm512_dpbusd_epi32(ha[r], _mm512_set1_epi32(static_cast<int>(a.Ah[r * Gh + g])), c);
    }
    const __m512 ss = _mm512_loadu_ps(a.qs->scale.data() + j), sh = _mm512_loadu_ps(a.qh->scale.data() + j);
    const int valid = std::min(16, a.M - j);
    const __mmask16 vmask = static_cast<__mmask16>(valid >= 16 ? 0xffff : ((1u << valid) - 1u));
    __mmask16 hit[R];
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const __m512 sv = _mm512_fmadd_ps(_mm512_maskz_cvtepi32_ps(0xffff, sa[r]),
                                        _mm512_mul_ps(ss, _mm512_set1_ps(a.ts[r])), _mm512_set1_ps(a.ms[r]));
      const __m512 hv = _mm512_fmadd_ps(_mm512_maskz_cvtepi32_ps(0xffff, ha[r]),
                                        _mm512_mul_ps(sh, _mm512_set1_ps(a.th[r])), _mm512_set1_ps(a.mh[r]));
      const __m512 v = _mm512_mul_ps(_mm512_maskz_max_ps(0xffff, sv, zero), _mm512_maskz_max_ps(0xffff, hv, zero));
      const float thr = kTopMode ? a.tops[r].val[a.k - 1] : a.heaps[r].thr;
      hit[r] = _mm512_mask_cmp_ps_mask(vmask, v, _mm512_set1_ps(thr), _CMP_GT_OQ);
      sa[r] = _mm512_castps_si512(v);  // keep the values for the rare insertions below
    }
    for (int r = 0; r < R; ++r) {
      unsigned m = hit[r];
      if (!m) continue;
      alignas(64) float tmp[16];
      _mm512_store_ps(tmp, _mm512_castsi512_ps(sa[r]));
      while (m) {
        const int b = __builtin_ctz(m);
        m &= m - 1;
        if (kTopMode) {
          if (tmp[b] > a.tops[r].val[a.k - 1]) top_insert<kTopMode == 2>(a.tops[r], tmp[b], j + b);
        } else if (tmp[b] > a.heaps[r].thr) {
          a.heaps[r].push(tmp[b], j + b);
        }
      }
    }
  }
}

#ifndef INSPIRE_VNNI_ROWS
#define INSPIRE_VNNI_ROWS 8
#endif
constexpr int kVnniRows = INSPIRE_VNNI_ROWS;  // library rows per register block of the 8-bit scan

bool has_vnni() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512vnni");
}
const bool kHasVnni = has_vnni();

// ---------------------------------------------------------------------------------------------
// Exact re-rank with a bound. The finest spin level (spin_bins^2 values, 60% of a row) is read
// last, and only when the pair can still beat the best so far: its intersection is at most the
// next level's (a sum of minima never exceeds the minimum of the sums), so the hist part, the
// coarser spin levels and that bound give an upper bound of cor; a pair whose bound is below
// the best is skipped. Every integer sum is the one signature_similarity computes and the float
// formula is the same, so a pair that is evaluated gets the identical cor, and the result of the
// re-rank is exactly that of evaluating every candidate. Measured on the 64 LPSB pairs of
// `inspire eval correspondence`: 62% of the candidates are dismissed by the bound, and with the
// next candidates' rows prefetched the re-rank takes 17% less CPU time.

// Vector-width abstraction shared by the AVX-512 and AVX2 forms of the kernels below: each op
// carries its instruction set; the kernel bodies are templates instantiated into `flatten`
// wrappers of the same instruction set, so one body serves both widths.
struct Avx512Ops {
  using I = __m512i;
  static constexpr int kU16 = 32;  // uint16 lanes
  __attribute__((target("avx512f,avx512bw"))) static I zero() { return _mm512_setzero_si512(); }
  __attribute__((target("avx512f,avx512bw"))) static I min_madd(const std::uint16_t* a, const std::uint16_t* b,
                                                                 const std::int16_t* w, I acc) {
    return _mm512_add_epi32(acc, _mm512_madd_epi16(_mm512_min_epu16(_mm512_loadu_si512(a), _mm512_loadu_si512(b)),
                                                   _mm512_loadu_si512(w)));
  }
  __attribute__((target("avx512f,avx512bw"))) static I add(I a, I b) { return _mm512_add_epi32(a, b); }
  __attribute__((target("avx512f,avx512bw"))) static std::int32_t hsum(I v) {
    // (The 256-bit extract intrinsics trip a -Wuninitialized false positive in GCC 12's headers.)
    alignas(64) std::int32_t lanes[16];
    _mm512_store_si512(lanes, v);
    std::int32_t s = 0;
    for (int l = 0; l < 16; ++l) s += lanes[l];
    return s;
  }
};
struct Avx2Ops {
  using I = __m256i;
  static constexpr int kU16 = 16;
  __attribute__((target("avx2"))) static I zero() { return _mm256_setzero_si256(); }
  __attribute__((target("avx2"))) static I min_madd(const std::uint16_t* a, const std::uint16_t* b, const std::int16_t* w,
                                                    I acc) {
    const __m256i m = _mm256_min_epu16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(a)),
                                       _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b)));
    return _mm256_add_epi32(acc, _mm256_madd_epi16(m, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(w))));
  }
  __attribute__((target("avx2"))) static I add(I a, I b) { return _mm256_add_epi32(a, b); }
  __attribute__((target("avx2"))) static std::int32_t hsum(I v) {
    __m128i x = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
    x = _mm_add_epi32(x, _mm_shuffle_epi32(x, 0x4e));
    x = _mm_add_epi32(x, _mm_shuffle_epi32(x, 0xb1));
    return _mm_cvtsi128_si32(x);
  }
};

// Every instantiation below is inlined into a `flatten` wrapper of its own instruction set, so
// no vector crosses a call with the baseline ABI (GCC warns about the templates themselves).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

// Weighted sum of minima over [from, to) (a multiple of kU16 values), two accumulators.
template <class V>
inline std::int32_t min_dot(const std::uint16_t* a, const std::uint16_t* b, const std::int16_t* w, std::size_t from,
                            std::size_t to) {
  typename V::I acc0 = V::zero(), acc1 = V::zero();
  std::size_t k = from;
  for (; k + 2 * V::kU16 <= to; k += 2 * V::kU16) {
    acc0 = V::min_madd(a + k, b + k, w + k, acc0);
    acc1 = V::min_madd(a + k + V::kU16, b + k + V::kU16, w + k + V::kU16, acc1);
  }
  if (k < to) acc0 = V::min_madd(a + k, b + k, w + k, acc0);
  return V::hsum(V::add(acc0, acc1));
}

// Row ranges of the bound (see RerankPlan).
struct BoundSums {
  std::int32_t level1 = 0;  // weighted minima of the second spin level
  std::int32_t coarse = 0;  // weighted minima of the spin levels past the second
  std::int32_t hist = 0;    // weighted minima of the SDF-distance part
};
struct RerankPlan {
  bool ok = false;               // the layout suits the bounded kernels (else plain correspondence)
  std::size_t fine = 0, l1 = 0;  // end of the finest spin level, of the second one
  std::size_t spin = 0, stride = 0;
  std::int32_t w0 = 0, w1 = 0;   // weights of the finest and second spin levels
  float spin_top = 0, spin_den = 0, hist_top = 0, hist_den = 0;  // as in signature_similarity
};

template <class V>
inline BoundSums bound_sums(const std::uint16_t* a, const std::uint16_t* b, const std::int16_t* w, const RerankPlan& p) {
  return {min_dot<V>(a, b, w, p.fine, p.l1), min_dot<V>(a, b, w, p.l1, p.spin), min_dot<V>(a, b, w, p.spin, p.stride)};
}
#pragma GCC diagnostic pop
__attribute__((target("avx512f,avx512bw"), flatten)) BoundSums bound_sums_avx512(const std::uint16_t* a, const std::uint16_t* b,
                                                                                 const std::int16_t* w, const RerankPlan& p) {
  return bound_sums<Avx512Ops>(a, b, w, p);
}
__attribute__((target("avx2"), flatten)) BoundSums bound_sums_avx2(const std::uint16_t* a, const std::uint16_t* b,
                                                                   const std::int16_t* w, const RerankPlan& p) {
  return bound_sums<Avx2Ops>(a, b, w, p);
}
__attribute__((target("avx512f,avx512bw"), flatten)) std::int32_t fine_sum_avx512(const std::uint16_t* a, const std::uint16_t* b,
                                                                                  const std::int16_t* w, const RerankPlan& p) {
  return min_dot<Avx512Ops>(a, b, w, 0, p.fine);
}
__attribute__((target("avx2"), flatten)) std::int32_t fine_sum_avx2(const std::uint16_t* a, const std::uint16_t* b,
                                                                    const std::int16_t* w, const RerankPlan& p) {
  return min_dot<Avx2Ops>(a, b, w, 0, p.fine);
}

RerankPlan make_rerank_plan(const LocalSignatures& q, Isa isa) {
  RerankPlan p;
  const LocalSignatures::Layout& L = q.layout();
  const std::size_t fine = static_cast<std::size_t>(L.spin_bins) * L.spin_bins;
  const std::size_t l1 = fine + fine / 4;
  constexpr float Q = LocalSignatures::kQuant;
  p.fine = fine;
  p.l1 = l1;
  p.spin = q.spin_padded();
  p.stride = q.stride();
  p.w0 = q.weights()[0];
  p.w1 = l1 <= p.spin ? q.weights()[fine] : 0;
  p.spin_top = Q * static_cast<float>(q.spin_weight_top());
  p.spin_den = Q * static_cast<float>(q.spin_weight_total());
  p.hist_top = Q * static_cast<float>(q.hist_weight_top());
  p.hist_den = Q * static_cast<float>(q.hist_weight_total());
  // Ranges of whole vectors of 32 values (true at the default 32 x 32 spin images), a second
  // level present with a positive weight.
  p.ok = isa != Isa::kScalar && L.spin_bins >= 8 && fine % 32 == 0 && (l1 - fine) % 32 == 0 && p.w1 > 0;
  return p;
}

// Candidate rows are scattered over the query's 10 MB of signatures: the part the bound reads
// is requested a few candidates ahead (the whole row: the re-rank took 20% longer).
constexpr int kPrefetchAhead = 2;
inline void prefetch_bound_region(const RerankPlan& p, const std::uint16_t* row) {
  const char* b = reinterpret_cast<const char*>(row + p.fine);
  const char* e = reinterpret_cast<const char*>(row + p.stride);
  for (; b < e; b += 64) __builtin_prefetch(b);
}

// cor of model row a and query row b when it can reach `best` (else a value below `best`, not the
// cor): the identical float of correspondence() whenever the pair is evaluated in full.
inline float bounded_cor(const RerankPlan& p, bool avx512, const std::uint16_t* a, const std::uint16_t* b,
                         const std::int16_t* w, float best) {
  const BoundSums s = avx512 ? bound_sums_avx512(a, b, w, p) : bound_sums_avx2(a, b, w, p);
  const float hist = (static_cast<float>(s.hist) + p.hist_top) / p.hist_den;
  // Sum of minima of the second level times the finest level's weight bounds the finest level.
  const std::int32_t fine_bound = s.level1 / p.w1 * p.w0;
  const float spin_ub = (static_cast<float>(fine_bound + s.level1 + s.coarse) + p.spin_top) / p.spin_den;
  if (spin_ub * hist < best) return spin_ub * hist;  // float rounding is monotone: cor <= this < best
  const std::int32_t fine = avx512 ? fine_sum_avx512(a, b, w, p) : fine_sum_avx2(a, b, w, p);
  const float spin = (static_cast<float>(fine + s.level1 + s.coarse) + p.spin_top) / p.spin_den;
  return spin * hist;
}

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
  FeatureTable spin_table, hist_table;
  PartSpace spin, hist;
  Isa isa = Isa::kScalar;  // instruction set used (options.simd, capped by the CPU)
  bool int8 = false;       // the 8-bit scan is used
  bool bf16 = false;       // the bfloat16 projection is used
  Int8Part spin8, hist8;
  std::vector<int> perm;    // query sample stored at position t is perm[t] (locality order)
  LocalSignatures sorted;   // the query's signatures in that order
  RerankPlan plan;          // the bounded exact re-rank (plan.ok: used)
};

CorrespondenceIndex::CorrespondenceIndex(LocalSignatures query, const CorrespondenceIndexOptions& options)
    : impl_(std::make_unique<Impl>()) {
  if (options.candidates < 1) throw InputError("correspondence index: candidates must be >= 1");
  if (options.spin_dims < 1 || options.hist_dims < 1) throw InputError("correspondence index: dims must be >= 1");
  if (options.threads < 0) throw InputError("correspondence index: threads must be >= 0");
  if (options.feature_order < 0 || options.feature_order > 3) throw InputError("correspondence index: feature_order must be in [0, 3]");  // width <= 7
  if (!(options.feature_period > 0) || !std::isfinite(options.feature_period))
    throw InputError("correspondence index: feature_period must be positive");
  Impl& m = *impl_;
  m.query = std::move(query);
  m.options = options;
  m.M = m.query.size();
  m.Mp = (m.M + 15) / 16 * 16;
  if (m.M == 0) return;
  m.spin_table = make_feature_table(options.feature_order, options.feature_period);
  m.hist_table = make_feature_table(options.feature_order, options.feature_period);
  auto build_spin = [&] {
    m.spin = build_space(m.query, true, m.spin_table, options.feature_levels, options.spin_dims, options.fit_samples, options.seed, m.Mp);
  };
  auto build_hist = [&] {
    m.hist = build_space(m.query, false, m.hist_table, options.feature_levels, options.hist_dims, options.fit_samples, options.seed + 1, m.Mp);
  };
  both_parts(options, build_spin, build_hist);
  finish_build();
}

CorrespondenceIndex::CorrespondenceIndex(LocalSignatures query, const CorrespondenceIndex& basis)
    : impl_(std::make_unique<Impl>()) {
  const Impl& b = *basis.impl_;
  if (b.M == 0) {  // nothing to borrow: fit anew
    *this = CorrespondenceIndex(std::move(query), b.options);
    return;
  }
  check_compatible(query, b.query);
  Impl& m = *impl_;
  m.query = std::move(query);
  m.options = b.options;
  m.M = m.query.size();
  m.Mp = (m.M + 15) / 16 * 16;
  if (m.M == 0) return;
  m.spin_table = b.spin_table;
  m.hist_table = b.hist_table;
  auto place = [&](PartSpace& ps, const PartSpace& from, const FeatureTable& table) {
    ps.map = from.map;
    ps.table = &table;
    ps.active = from.active;
    ps.active_bits = from.active_bits;
    ps.dims = from.dims;
    ps.active_dims = from.active_dims;
    ps.U = from.U;
    ps.mu = query_mean(ps, m.query);  // the new query's values in dims the basis never saw are left out
    place_query(ps, m.query, m.Mp);
  };
  both_parts(m.options, [&] { place(m.spin, b.spin, m.spin_table); }, [&] { place(m.hist, b.hist, m.hist_table); });
  finish_build();
}

void CorrespondenceIndex::finish_build() {
  Impl& m = *impl_;
  const CorrespondenceIndexOptions& options = m.options;
  const int Mp = m.Mp;
  const PartSpace& sp = m.spin;
  m.perm = locality_order(m.M, sp.dims, [&](int j, int k) { return sp.coords[static_cast<size_t>(k) * Mp + static_cast<size_t>(j)]; });
  permute_columns(m.spin, m.perm, m.Mp);
  permute_columns(m.hist, m.perm, m.Mp);
  m.sorted = LocalSignatures(m.query.layout(), m.M);
  for (int t = 0; t < m.M; ++t)
    std::memcpy(m.sorted.mutable_row(t), m.query.row(m.perm[static_cast<size_t>(t)]), m.query.stride() * sizeof(std::uint16_t));
  m.isa = kIsa;
  if (options.simd == CorrespondenceSimd::kAvx2 && m.isa == Isa::kAvx512) m.isa = Isa::kAvx2;
  if (options.simd == CorrespondenceSimd::kScalar) m.isa = Isa::kScalar;
  m.int8 = options.int8_scan && kHasVnni && m.isa == Isa::kAvx512;
  m.bf16 = options.bf16_projection && kHasBf16 && m.isa == Isa::kAvx512;
  m.plan = make_rerank_plan(m.query, m.isa);
  if (m.int8) {
    m.spin8 = make_int8_part(m.spin, m.M, m.Mp);
    m.hist8 = make_int8_part(m.hist, m.M, m.Mp);
  }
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

  const ScanKernel kScan = scan_kernel(m.isa);
  const int R = m.int8 ? kVnniRows : kScan.rows;
  const int ds1 = m.spin.dims + 1, dh1 = m.hist.dims + 1;
  const int k = std::min(m.options.candidates, m.M);
  const int Gs = m.spin8.groups, Gh = m.hist8.groups;
  std::vector<int> cand(static_cast<size_t>(N) * k);
  std::vector<float> cval(static_cast<size_t>(N) * k);  // approximate values, descending per row
  std::vector<int> ncand(static_cast<size_t>(N), 0);
  std::vector<float> As(static_cast<size_t>(N) * ds1), Ah(static_cast<size_t>(N) * dh1);
  // 8-bit form of the coordinates (int8 scan only).
  std::vector<std::uint32_t> cs8(m.int8 ? static_cast<size_t>(N) * Gs : 0), ch8(m.int8 ? static_cast<size_t>(N) * Gh : 0);
  std::vector<float> ts(static_cast<size_t>(N)), th(static_cast<size_t>(N)), ms(static_cast<size_t>(N)), mh(static_cast<size_t>(N));
  std::atomic<long long> exact_pairs{0};
  std::mutex stats_mu;
  double project_ms = 0, scan_ms = 0, rerank_ms = 0;
  auto add_time = [&](double& into, double t) {
    std::lock_guard<std::mutex> lock(stats_mu);
    into += t;
  };

  // Phase 1: each library row's coordinates in the query's subspaces.
  parallel_blocks(N, m.options.threads, 256, [&](int b0, int b1) {
    const double t0 = stats ? cpu_now_ms() : 0.0;
    for (int i = b0; i < b1; ++i) {
      const size_t u = static_cast<size_t>(i);
      model_coords(m.isa, m.bf16, model.row(i), m.spin, As.data() + u * ds1);
      model_coords(m.isa, m.bf16, model.row(i), m.hist, Ah.data() + u * dh1);
      if (m.int8) {
        quantize_row(As.data() + u * ds1, m.spin.dims, Gs, cs8.data() + u * Gs, ts[u], ms[u]);
        quantize_row(Ah.data() + u * dh1, m.hist.dims, Gh, ch8.data() + u * Gh, th[u], mh[u]);
      }
    }
    if (stats) add_time(project_ms, cpu_now_ms() - t0);
  });
  // Rows in a locality order of their spin coordinates: consecutive rows are similar, so the
  // re-rank finds the candidates' signatures still in cache.
  const std::vector<int> order =
      locality_order(N, m.spin.dims, [&](int i, int d) { return As[static_cast<size_t>(i) * ds1 + static_cast<size_t>(d)]; });

  // Phase 2: the scan, in groups of R rows.
  const int groups = (N + R - 1) / R;
  const int top_mode = !m.int8 ? 0 : (k <= 16 ? 1 : (k <= 32 ? 2 : 0));
  parallel_blocks(groups, m.options.threads, 16, [&](int g0, int g1) {
    const double t0 = stats ? cpu_now_ms() : 0.0;
    const int cap = 4 * k;
    std::vector<std::uint64_t> buf(static_cast<size_t>(R) * cap);
    std::vector<TopK> heaps(static_cast<size_t>(R));
    std::vector<TopSimd> tops(static_cast<size_t>(R));
    std::vector<std::uint32_t> gs8(static_cast<size_t>(R) * Gs, 0x80808080u), gh8(static_cast<size_t>(R) * Gh, 0x80808080u);
    std::vector<float> gts(static_cast<size_t>(R), 1.0f), gth(static_cast<size_t>(R), 1.0f), gms(static_cast<size_t>(R), 0.0f),
        gmh(static_cast<size_t>(R), 0.0f);
    std::vector<float> gAs(static_cast<size_t>(R) * ds1, 0.0f), gAh(static_cast<size_t>(R) * dh1, 0.0f);
    for (int g = g0; g < g1; ++g) {
      const int rn = std::min(R, N - g * R);
      auto row_of = [&](int r) { return order[static_cast<size_t>(g * R + r)]; };
      for (int r = 0; r < R; ++r) heaps[static_cast<size_t>(r)] = TopK{k, cap, 0, -std::numeric_limits<float>::infinity(), buf.data() + static_cast<size_t>(r) * cap};
      if (m.int8) {
        for (int r = 0; r < rn; ++r) {
          const size_t u = static_cast<size_t>(row_of(r));
          std::copy_n(cs8.data() + u * Gs, Gs, gs8.data() + static_cast<size_t>(r) * Gs);
          std::copy_n(ch8.data() + u * Gh, Gh, gh8.data() + static_cast<size_t>(r) * Gh);
          gts[static_cast<size_t>(r)] = ts[u];
          gth[static_cast<size_t>(r)] = th[u];
          gms[static_cast<size_t>(r)] = ms[u];
          gmh[static_cast<size_t>(r)] = mh[u];
        }
        for (int r = rn; r < R; ++r) gms[static_cast<size_t>(r)] = gmh[static_cast<size_t>(r)] = 0.0f;  // padding rows
        ScanArgs8 a{gs8.data(), gh8.data(), gts.data(), gth.data(), gms.data(), gmh.data(), &m.spin8, &m.hist8, m.M, m.Mp,
                    heaps.data(), tops.data(), k};
        for (auto& t : tops) t.clear();
        if (top_mode == 1) {
          scan_vnni<1, kVnniRows>(a);
        } else if (top_mode == 2) {
          scan_vnni<2, kVnniRows>(a);
        } else {
          scan_vnni<0, kVnniRows>(a);
        }
      } else {
        for (int r = 0; r < R; ++r) {
          if (r < rn) {
            const size_t u = static_cast<size_t>(row_of(r));
            std::copy_n(As.data() + u * ds1, ds1, gAs.data() + static_cast<size_t>(r) * ds1);
            std::copy_n(Ah.data() + u * dh1, dh1, gAh.data() + static_cast<size_t>(r) * dh1);
          } else {
            std::fill_n(gAs.data() + static_cast<size_t>(r) * ds1, ds1, 0.0f);
            std::fill_n(gAh.data() + static_cast<size_t>(r) * dh1, dh1, 0.0f);
          }
        }
        ScanArgs a{gAs.data(), gAh.data(), ds1, dh1, m.spin.coords.data(), m.hist.coords.data(), m.M, m.Mp, heaps.data()};
        kScan.fn(a);
      }
      for (int r = 0; r < rn; ++r) {
        const size_t row = static_cast<size_t>(row_of(r));
        int c = 0;
        if (top_mode) {
          const TopSimd& t = tops[static_cast<size_t>(r)];
          for (int l = 0; l < k; ++l)
            if (t.idx[l] >= 0) {
              cval[row * k + static_cast<size_t>(c)] = t.val[l];
              cand[row * k + static_cast<size_t>(c++)] = t.idx[l];
            }
        } else {
          TopK& h = heaps[static_cast<size_t>(r)];
          h.cut();
          std::sort(h.buf, h.buf + h.size, std::greater<std::uint64_t>());
          for (int t = 0; t < h.size; ++t) {
            cval[row * k + static_cast<size_t>(c)] = TopK::value(h.buf[t]);
            cand[row * k + static_cast<size_t>(c++)] = TopK::index(h.buf[t]);
          }
        }
        ncand[row] = c;
      }
    }
    if (stats) add_time(scan_ms, cpu_now_ms() - t0);
  });

  const int rerank_min = std::max(1, m.options.rerank_min);
  const float margin = m.options.rerank_margin < 0 ? std::numeric_limits<float>::infinity() : m.options.rerank_margin;
  // Phase 3: exact re-rank of the candidates, rows in the locality order (the query is stored in
  // one too): consecutive rows share about a third of their candidates, which are then still in
  // cache.
  const bool avx512 = m.isa == Isa::kAvx512;
  const std::int16_t* w = m.query.weights();
  parallel_blocks(N, m.options.threads, 256, [&](int b0, int b1) {
    const double t0 = stats ? cpu_now_ms() : 0.0;
    long long pairs = 0;
    for (int o = b0; o < b1; ++o) {
      const int i = order[static_cast<size_t>(o)];
      float b = -1.0f;
      int bj = std::numeric_limits<int>::max();
      const int nc = ncand[static_cast<size_t>(i)];
      const int* c = cand.data() + static_cast<size_t>(i) * k;
      const float* cv = cval.data() + static_cast<size_t>(i) * k;
      int t = 0;
      for (; t < nc; ++t) {
        // Candidates come best first by the approximation; past the first rerank_min, stop at
        // the first whose approximate value is more than rerank_margin below the exact best.
        if (t >= rerank_min && cv[t] < b - margin) break;
        if (m.plan.ok && t + kPrefetchAhead < nc) prefetch_bound_region(m.plan, m.sorted.row(c[t + kPrefetchAhead]));
        const float v = m.plan.ok ? bounded_cor(m.plan, avx512, model.row(i), m.sorted.row(c[t]), w, b)
                                  : correspondence(model, i, m.sorted, c[t]);
        const int j = m.perm[static_cast<size_t>(c[t])];
        if (v > b || (v == b && j < bj)) {  // ties to the lowest query index
          b = v;
          bj = j;
        }
      }
      pairs += t;
      if (nc == 0) {  // every approximation was NaN: exact over all query samples
        for (int j = 0; j < m.M; ++j) best_of(model, i, m.query, &j, 1, b, bj);
        pairs += m.M;
      }
      res.score[static_cast<size_t>(i)] = b;
      res.best_match[static_cast<size_t>(i)] = bj;
    }
    exact_pairs += pairs;
    if (stats) {
      const double t1 = cpu_now_ms();
      std::lock_guard<std::mutex> lock(stats_mu);
      rerank_ms += t1 - t0;
    }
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
