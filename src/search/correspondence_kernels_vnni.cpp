// The 8-bit scan (search/correspondence_kernels.h; AVX-512 F + BW + VNNI): both sides' PCA
// coordinates quantized to 8 bits, 4 dimensions per vpdpbusd lane, and the best 16 or 32
// candidates of a row kept in AVX-512 registers (TopSimd). The quantization itself is scalar.
#include <immintrin.h>

#include <cmath>

#include "search/correspondence_kernels.h"

namespace inspire::correspondence_internal {

namespace {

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

template <int kTopMode, int R>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) void scan_vnni_rows(const ScanArgs8& a) {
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

}  // namespace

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

void scan_vnni(int top_mode, const ScanArgs8& a) {
  if (top_mode == 1) {
    scan_vnni_rows<1, kVnniRows>(a);
  } else if (top_mode == 2) {
    scan_vnni_rows<2, kVnniRows>(a);
  } else {
    scan_vnni_rows<0, kVnniRows>(a);
  }
}

}  // namespace inspire::correspondence_internal
