// The AVX2 kernels (search/correspondence_kernels.h): projection (AVX2 + FMA + BMI1), float
// scan (AVX2 + FMA) and the re-rank's sums of minima (AVX2).
#include <immintrin.h>

#include <utility>

#include "search/correspondence_kernels.h"

namespace inspire::correspondence_internal {

namespace {

__attribute__((target("avx2,fma"), always_inline)) inline __m256 fma256(float a, const float* x, __m256 acc) {
  return _mm256_fmadd_ps(_mm256_set1_ps(a), _mm256_loadu_ps(x), acc);
}

// The non-zero stored values of a row are found 16 at a time with a vector compare and visited
// through the set bits (a branch per value would mispredict on these ~10%-dense rows); the
// feature's 2 ORDER + 1 values are formed in registers and alternate between two accumulator
// sets to hide the FMA latency. V vectors of 8 floats per accumulator set.
template <int V, int ORDER>
__attribute__((target("avx2,fma,bmi"))) void coords_avx2(const std::uint16_t* row, const PartSpace& ps, float* out) {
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

#define INSPIRE_REP4(X) X(0) X(1) X(2) X(3)

// Vector width of the re-rank's sums (correspondence_kernels.h, min_dot).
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

}  // namespace

bool model_coords_avx2(const std::uint16_t* row, const PartSpace& ps, float* out) {
  // 2 BLOCKS vectors of 8 floats span Uext's dpad = 16 BLOCKS.
  return with_order_and_blocks(ps, [&](auto order, auto blocks) {
    coords_avx2<2 * decltype(blocks)::value, decltype(order)::value>(row, ps, out);
  });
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
static_assert(kAvx2ScanRows == 4, "scan_avx2 blocks 4 rows (INSPIRE_REP4)");

__attribute__((target("avx2"), flatten)) BoundSums bound_sums_avx2(const std::uint16_t* a, const std::uint16_t* b,
                                                                   const std::int16_t* w, const RerankPlan& p) {
  return bound_sums<Avx2Ops>(a, b, w, p);
}
__attribute__((target("avx2"), flatten)) std::int32_t fine_sum_avx2(const std::uint16_t* a, const std::uint16_t* b,
                                                                    const std::int16_t* w, const RerankPlan& p) {
  return min_dot<Avx2Ops>(a, b, w, 0, p.fine);
}

}  // namespace inspire::correspondence_internal
