// Internal to search/correspondence (not a public API): the feature map of the local
// signatures' pyramid-match kernel and the principal subspaces of a query's features, which the
// approximate search of CorrespondenceIndex scans in (correspondence.h, step 1).
//
// Feature map: per part (spin image, SDF-distance histogram), sqrt(w_l / W) * psi(count / Q) for
// every stored value of level l, psi a feature map of min(x, y) (FeatureTable), so that
// <phi_a, phi_b> + w_top / W approximates the pyramid match. The features are projected onto the
// principal subspace of the query's features (PartSpace).
//
// Everything here is a value or a pure function of its arguments; a built PartSpace is read-only
// and safe to share between threads.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#include "descriptors/local_signature.h"

namespace inspire::correspondence_internal {

// One part of a signature row and the weights of its feature map.
struct PartMap {
  std::size_t begin = 0, end = 0;  // range of the part in a signature row
  std::vector<float> scale;        // per stored value (end - begin): sqrt(w / W), 0 on padding
  float top = 0;                   // w_top / W: the implicit 1 x 1 level
};

// The spin part (spin = true) or the SDF-distance part of `s`'s layout.
PartMap part_map(const LocalSignatures& s, bool spin);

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

// The table of `order` frequencies (0 to 3) at sampling period `period` (> 0).
FeatureTable make_feature_table(int order, float period);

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

// Sparse feature of one row's part: (active index, value) pairs into `out` (cleared first).
void sparse_feature(const std::uint16_t* row, const PartSpace& ps, std::vector<std::pair<int, float>>& out);

// float -> bfloat16, round to nearest even (no NaNs here).
inline std::uint16_t to_bf16(float x) {
  std::uint32_t b;
  std::memcpy(&b, &x, 4);
  b += 0x7fffu + ((b >> 16) & 1u);
  return static_cast<std::uint16_t>(b >> 16);
}

// The query's mean feature over the part's active dims (ps.map, ps.active, ps.table set).
Eigen::VectorXf query_mean(const PartSpace& ps, const LocalSignatures& q);

// The part's principal subspace of `want_dims` components (fewer when the query has fewer
// active dims or samples), fitted to `fit_samples` query samples picked by `seed` (<= 0: all),
// and the query placed in it (place_query) with Mp (>= q.size(), a multiple of 16) columns.
// `table` must outlive the result.
PartSpace build_space(const LocalSignatures& q, bool spin, const FeatureTable& table, int want_dims, int fit_samples,
                      std::uint64_t seed, int Mp);

// What follows from the subspace U and the mean mu (set in ps): Umu, the projection tables
// (Uext, Ubf) and the query's coordinates, Mp columns.
void place_query(PartSpace& ps, const LocalSignatures& q, int Mp);

// A locality order of M items in a space of `dims` coordinates, coord(item, k) the k-th:
// recursive median splits on the widest of the first few coordinates (k-d tree leaves of at
// most 16 items). Stored in this order, the query's candidates of one library sample fall into a
// few contiguous blocks, and consecutive library rows are similar.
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
void permute_columns(PartSpace& ps, const std::vector<int>& order, int Mp);

}  // namespace inspire::correspondence_internal
