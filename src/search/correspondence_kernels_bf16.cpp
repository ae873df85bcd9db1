// The AVX-512 BF16 projection (search/correspondence_kernels.h): the library-side product of
// model_coords with two feature values per dot-product lane (vdpbf16ps), half the instructions
// of the float form; bfloat16 keeps 8 bits of mantissa, finer than the 8-bit coordinates the
// scan uses next.
#include <immintrin.h>

#include <utility>

#include "search/correspondence_kernels.h"

namespace inspire::correspondence_internal {

namespace {

// As coords_avx512 (correspondence_kernels_avx512.cpp), on ps.Ubf.
template <int V, int ORDER>
__attribute__((target("avx512f,avx512bw,avx512bf16"))) void coords_bf16(const std::uint16_t* row, const PartSpace& ps,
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

}  // namespace

bool model_coords_bf16(const std::uint16_t* row, const PartSpace& ps, float* out) {
  return with_order_and_blocks(ps, [&](auto order, auto blocks) {
    coords_bf16<decltype(blocks)::value, decltype(order)::value>(row, ps, out);
  });
}

}  // namespace inspire::correspondence_internal
