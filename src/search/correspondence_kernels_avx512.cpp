// The AVX-512 float kernels (search/correspondence_kernels.h; AVX-512 F + BW): projection,
// float scan and the re-rank's sums of minima.
#include <immintrin.h>

#include <utility>

#include "search/correspondence_kernels.h"

namespace inspire::correspondence_internal {

namespace {

__attribute__((target("avx512f"), always_inline)) inline __m512 fma512(float a, const float* x, __m512 acc) {
  return _mm512_fmadd_ps(_mm512_set1_ps(a), _mm512_loadu_ps(x), acc);
}

// The non-zero stored values of a row are found 32 at a time with a vector compare and visited
// through the set bits (a branch per value would mispredict on these ~10%-dense rows); the
// feature's 2 ORDER + 1 values are formed in registers and alternate between two accumulator
// sets to hide the FMA latency. V vectors of 16 floats per accumulator set.
template <int V, int ORDER>
__attribute__((target("avx512f,avx512bw"))) void coords_avx512(const std::uint16_t* row, const PartSpace& ps, float* out) {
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

#define INSPIRE_REP8(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7)

// Vector width of the re-rank's sums (correspondence_kernels.h, min_dot).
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

}  // namespace

bool model_coords_avx512(const std::uint16_t* row, const PartSpace& ps, float* out) {
  return with_order_and_blocks(ps, [&](auto order, auto blocks) {
    coords_avx512<decltype(blocks)::value, decltype(order)::value>(row, ps, out);
  });
}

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
static_assert(kAvx512ScanRows == 8, "scan_avx512 blocks 8 rows (INSPIRE_REP8)");

__attribute__((target("avx512f,avx512bw"), flatten)) BoundSums bound_sums_avx512(const std::uint16_t* a, const std::uint16_t* b,
                                                                                 const std::int16_t* w, const RerankPlan& p) {
  return bound_sums<Avx512Ops>(a, b, w, p);
}
__attribute__((target("avx512f,avx512bw"), flatten)) std::int32_t fine_sum_avx512(const std::uint16_t* a, const std::uint16_t* b,
                                                                                  const std::int16_t* w, const RerankPlan& p) {
  return min_dot<Avx512Ops>(a, b, w, 0, p.fine);
}

}  // namespace inspire::correspondence_internal
