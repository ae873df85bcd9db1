// Internal to search/correspondence (not a public API): the vectorized kernels of the
// approximate search (correspondence.h, steps 2-3), one source file per instruction-set family:
//   correspondence_kernels_scalar.cpp  any x86-64 CPU (the fallback, and the reference of tests)
//   correspondence_kernels_avx2.cpp    AVX2 + FMA (+ BMI1 for the projection)
//   correspondence_kernels_avx512.cpp  AVX-512 F + BW, float
//   correspondence_kernels_bf16.cpp    AVX-512 BF16: the library-side projection in bfloat16
//   correspondence_kernels_vnni.cpp    AVX-512 VNNI: the scan on 8-bit coordinates
// Each kernel carries its instruction set in a target attribute (no per-file compile flags); a
// caller must check the CPU first (search/correspondence_dispatch.h picks them). All kernels
// are pure functions of their arguments (they write only their outputs).
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <type_traits>
#include <vector>

#include "search/correspondence_features.h"

namespace inspire::correspondence_internal {

// The float kernel families, best last (BF16 and VNNI are options on top of kAvx512).
enum class Isa { kScalar, kAvx2, kAvx512 };

// ---- library row coordinates: out[0, d] = [U^T phi_p, phi_p . mu + top] (d + 1 floats) of one
// row's part, the sparse feature of the row times ps.Uext.
//
// The vector forms are templates over the feature order (ORDER, 0 to 3) and the width of Uext's
// rows in blocks of 16 floats (dpad / 16, 1 to 4); with_order_and_blocks calls
// f(integral_constant ORDER, integral_constant BLOCKS) for the part's values, or returns false.
template <class F>
bool with_order_and_blocks(const PartSpace& ps, const F& f) {
  auto blocks = [&](auto order) {
    switch (ps.dpad / 16) {
      case 1: f(order, std::integral_constant<int, 1>{}); return true;
      case 2: f(order, std::integral_constant<int, 2>{}); return true;
      case 3: f(order, std::integral_constant<int, 3>{}); return true;
      case 4: f(order, std::integral_constant<int, 4>{}); return true;
      default: return false;
    }
  };
  switch (ps.table->order) {
    case 0: return blocks(std::integral_constant<int, 0>{});
    case 1: return blocks(std::integral_constant<int, 1>{});
    case 2: return blocks(std::integral_constant<int, 2>{});
    case 3: return blocks(std::integral_constant<int, 3>{});
    default: return false;
  }
}

void model_coords_scalar(const std::uint16_t* row, const PartSpace& ps, float* out);
// The vector forms for ps.dims <= 63 and feature orders 0 to 3; false (nothing written) otherwise.
bool model_coords_avx2(const std::uint16_t* row, const PartSpace& ps, float* out);
bool model_coords_avx512(const std::uint16_t* row, const PartSpace& ps, float* out);
bool model_coords_bf16(const std::uint16_t* row, const PartSpace& ps, float* out);  // ps.Ubf

// ---- top-k of one row: values above a threshold are appended to a buffer of 4k; a full buffer
// is cut back to its k best (nth_element) and the threshold rises to the k-th value. Cheaper
// than a heap when most insertions happen early.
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
  // Out of line: rare (a full buffer), and inlined it would grow every scan loop around push().
  __attribute__((noinline)) void cut() {
    if (size <= k) return;
    std::nth_element(buf, buf + (k - 1), buf + size, std::greater<std::uint64_t>());
    size = k;
    thr = value(buf[k - 1]);
  }
};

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

// ---- float scan: R library rows against all Mp query columns: approx = max(s, 0) * max(h, 0)
// with s = A_s[r] . CS[:, j], h = A_h[r] . CH[:, j]; pushes columns j < M above each row's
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

constexpr int kScalarScanRows = 4;  // R of scan_scalar
constexpr int kAvx2ScanRows = 4;    // R of scan_avx2
constexpr int kAvx512ScanRows = 8;  // R of scan_avx512
void scan_scalar(const ScanArgs& a);
void scan_avx2(const ScanArgs& a);
void scan_avx512(const ScanArgs& a);

// ---- 8-bit scan (AVX-512 VNNI): the PCA coordinates of both sides quantized to 8 bits (query:
// one scale per column, library: one per row), 4 dimensions per dpbusd lane; the mean term
// (phi_p . mu + top) stays in float. Four times the products per instruction of the float scan.

struct Int8Part {
  int groups = 0;                   // G = ceil(d / 4)
  std::vector<std::int8_t> codes;   // G x Mp x 4: column j's dims 4g..4g+3 contiguous
  std::vector<float> scale;         // Mp: column scales
  std::vector<std::int32_t> corr;   // Mp: 128 * sum of the column's codes (offset of unsigned codes)
};

// The query side of a part: its M columns (of Mp) quantized.
Int8Part make_int8_part(const PartSpace& ps, int M, int Mp);
// One library row's part: codes (G words of 4 unsigned bytes, value + 128), scale, mean term,
// from its d + 1 float coordinates.
void quantize_row(const float* coords, int d, int groups, std::uint32_t* codes, float& scale, float& mean);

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
  TopK* heaps;   // R (used when top_mode is 0)
  TopSimd* tops; // R (used when top_mode is 1: k <= 16, or 2: k <= 32)
  int k;         // candidates
};

#ifndef INSPIRE_VNNI_ROWS
#define INSPIRE_VNNI_ROWS 8
#endif
constexpr int kVnniRows = INSPIRE_VNNI_ROWS;  // library rows per register block of the 8-bit scan (R)
// top_mode as in ScanArgs8.
void scan_vnni(int top_mode, const ScanArgs8& a);

// ---- exact re-rank (search/correspondence_rerank.h): weighted sums of minima over row ranges.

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

BoundSums bound_sums_avx2(const std::uint16_t* a, const std::uint16_t* b, const std::int16_t* w, const RerankPlan& p);
BoundSums bound_sums_avx512(const std::uint16_t* a, const std::uint16_t* b, const std::int16_t* w, const RerankPlan& p);
// Weighted minima of the finest spin level.
std::int32_t fine_sum_avx2(const std::uint16_t* a, const std::uint16_t* b, const std::int16_t* w, const RerankPlan& p);
std::int32_t fine_sum_avx512(const std::uint16_t* a, const std::uint16_t* b, const std::int16_t* w, const RerankPlan& p);

// The body of those sums, shared by the AVX2 and AVX-512 files: V is a vector-width type of
// static ops that carry their instruction set (Avx2Ops, Avx512Ops); each instantiation is
// inlined into a `flatten` wrapper of the same instruction set, so no vector crosses a call
// with the baseline ABI (GCC warns about the templates themselves).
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

template <class V>
inline BoundSums bound_sums(const std::uint16_t* a, const std::uint16_t* b, const std::int16_t* w, const RerankPlan& p) {
  return {min_dot<V>(a, b, w, p.fine, p.l1), min_dot<V>(a, b, w, p.l1, p.spin), min_dot<V>(a, b, w, p.spin, p.stride)};
}
#pragma GCC diagnostic pop

}  // namespace inspire::correspondence_internal
