#include "descriptors/histogram_pyramid.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>
#include <stdexcept>
#include <string>

#include "core/cpu_features.h"
#include "core/error.h"
#include "core/fnv1a.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define INSPIRE_X86 1
#endif

namespace inspire {

namespace {

constexpr std::size_t kPad = 32;  // levels are padded to multiples of 32 uint16 (64 bytes)

bool is_pow2(int v) { return v > 0 && (v & (v - 1)) == 0; }

int log2_int(int v) {
  int l = 0;
  while ((1 << l) < v) ++l;
  return l;
}

int dims_of(HistogramLayout layout) { return layout == HistogramLayout::kSymmetricCube ? 3 : 1; }

int max_base_bins(HistogramLayout layout) { return layout == HistogramLayout::kSymmetricCube ? 256 : 4096; }

constexpr int kMaxChannels = 64;

void check_channels(int channels, const char* what) {
  if (channels < 1 || channels > kMaxChannels)
    throw InputError(std::string(what) + ": channel count " + std::to_string(channels) + " is not in [1, " +
                     std::to_string(kMaxChannels) + "]");
}

void check_layout(HistogramLayout layout, int base_bins, const char* what) {
  if (layout != HistogramLayout::kLine && layout != HistogramLayout::kSymmetricCube)
    throw InputError(std::string(what) + ": unknown histogram layout");
  if (!is_pow2(base_bins) || base_bins > max_base_bins(layout))
    throw InputError(std::string(what) + ": base resolution " + std::to_string(base_bins) +
                     " is not a power of two in [1, " + std::to_string(max_base_bins(layout)) + "]");
}

std::size_t round_up(std::size_t n, std::size_t m) { return (n + m - 1) / m * m; }

// Rows of a level for the blob's row bitmap: cube rows are the folded (a, b) rows of `res`
// bins; a line is cut in rows of up to 16 bins. `channels` histograms: their rows in order.
void level_rows(HistogramLayout layout, int res, int channels, std::size_t& rows, std::size_t& row_len) {
  if (layout == HistogramLayout::kSymmetricCube) {
    rows = static_cast<std::size_t>(res) * static_cast<std::size_t>(res + 1) / 2;
    row_len = static_cast<std::size_t>(res);
  } else {
    row_len = static_cast<std::size_t>(std::min(res, 16));
    rows = static_cast<std::size_t>(res) / row_len;
  }
  rows *= static_cast<std::size_t>(channels);
}

// ---- Sum of bin-wise minima of two uint16 arrays (n a multiple of kPad) -----------------------

std::uint64_t minsum_scalar(const std::uint16_t* a, const std::uint16_t* b, std::size_t n) {
  std::uint64_t s = 0;
  for (std::size_t i = 0; i < n; ++i) s += std::min(a[i], b[i]);
  return s;
}

#if INSPIRE_X86
__attribute__((target("sse4.1"))) std::uint64_t minsum_sse41(const std::uint16_t* a, const std::uint16_t* b,
                                                             std::size_t n) {
  std::uint64_t total = 0;
  const __m128i lo = _mm_set1_epi32(0xFFFF);
  std::size_t i = 0;
  while (i + 16 <= n) {
    // 32-bit lanes gather at most 2 * 4096 values of < 2^16 per chunk: no overflow.
    const std::size_t end = std::min(n, i + (std::size_t{1} << 15)) / 16 * 16;
    __m128i acc0 = _mm_setzero_si128(), acc1 = _mm_setzero_si128();
    for (; i < end; i += 16) {
      const __m128i m0 = _mm_min_epu16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(a + i)),
                                       _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + i)));
      const __m128i m1 = _mm_min_epu16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(a + i + 8)),
                                       _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + i + 8)));
      acc0 = _mm_add_epi32(acc0, _mm_add_epi32(_mm_and_si128(m0, lo), _mm_and_si128(m1, lo)));
      acc1 = _mm_add_epi32(acc1, _mm_add_epi32(_mm_srli_epi32(m0, 16), _mm_srli_epi32(m1, 16)));
    }
    alignas(16) std::uint32_t lanes[8];
    _mm_store_si128(reinterpret_cast<__m128i*>(lanes), acc0);
    _mm_store_si128(reinterpret_cast<__m128i*>(lanes + 4), acc1);
    for (std::uint32_t v : lanes) total += v;
  }
  for (; i < n; ++i) total += std::min(a[i], b[i]);
  return total;
}

__attribute__((target("avx2"))) std::uint64_t minsum_avx2(const std::uint16_t* a, const std::uint16_t* b,
                                                          std::size_t n) {
  std::uint64_t total = 0;
  const __m256i lo = _mm256_set1_epi32(0xFFFF);
  std::size_t i = 0;
  while (i + 32 <= n) {
    const std::size_t end = std::min(n, i + (std::size_t{1} << 15)) / 32 * 32;
    __m256i acc0 = _mm256_setzero_si256(), acc1 = _mm256_setzero_si256();
    for (; i < end; i += 32) {
      const __m256i m0 = _mm256_min_epu16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + i)),
                                          _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + i)));
      const __m256i m1 = _mm256_min_epu16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + i + 16)),
                                          _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + i + 16)));
      acc0 = _mm256_add_epi32(acc0, _mm256_add_epi32(_mm256_and_si256(m0, lo), _mm256_and_si256(m1, lo)));
      acc1 = _mm256_add_epi32(acc1, _mm256_add_epi32(_mm256_srli_epi32(m0, 16), _mm256_srli_epi32(m1, 16)));
    }
    alignas(32) std::uint32_t lanes[16];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), acc0);
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes + 8), acc1);
    for (std::uint32_t v : lanes) total += v;
  }
  for (; i < n; ++i) total += std::min(a[i], b[i]);
  return total;
}
#endif

using MinSumFn = std::uint64_t (*)(const std::uint16_t*, const std::uint16_t*, std::size_t);

MinSumFn resolve_minsum() {
#if INSPIRE_X86
  if (cpu_features().avx2) return minsum_avx2;
  if (cpu_features().sse41) return minsum_sse41;
#endif
  return minsum_scalar;
}

const MinSumFn g_minsum = resolve_minsum();

// Sum of minima of the rows `rows` (nrows consecutive rows of row_len values) against the rows
// ids[0..nrows) of the dense query level q. row_len is a multiple of 16.
std::uint64_t rows_minsum_scalar(const std::uint16_t* q, const std::uint16_t* rows, const std::uint16_t* ids,
                                 std::size_t nrows, std::size_t row_len) {
  std::uint64_t s = 0;
  for (std::size_t r = 0; r < nrows; ++r) s += minsum_scalar(q + ids[r] * row_len, rows + r * row_len, row_len);
  return s;
}

#if INSPIRE_X86
__attribute__((target("sse4.1"))) std::uint64_t rows_minsum_sse41(const std::uint16_t* q, const std::uint16_t* rows,
                                                                  const std::uint16_t* ids, std::size_t nrows,
                                                                  std::size_t row_len) {
  std::uint64_t total = 0;
  const __m128i lo = _mm_set1_epi32(0xFFFF);
  std::size_t r = 0;
  while (r < nrows) {
    const std::size_t end = std::min(nrows, r + 1024);  // lanes stay far below 2^32
    __m128i acc0 = _mm_setzero_si128(), acc1 = _mm_setzero_si128();
    for (; r < end; ++r) {
      const std::uint16_t* a = q + ids[r] * row_len;
      const std::uint16_t* b = rows + r * row_len;
      for (std::size_t k = 0; k < row_len; k += 8) {
        const __m128i m = _mm_min_epu16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(a + k)),
                                        _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + k)));
        acc0 = _mm_add_epi32(acc0, _mm_and_si128(m, lo));
        acc1 = _mm_add_epi32(acc1, _mm_srli_epi32(m, 16));
      }
    }
    alignas(16) std::uint32_t lanes[8];
    _mm_store_si128(reinterpret_cast<__m128i*>(lanes), acc0);
    _mm_store_si128(reinterpret_cast<__m128i*>(lanes + 4), acc1);
    for (std::uint32_t v : lanes) total += v;
  }
  return total;
}

__attribute__((target("avx2"))) std::uint64_t rows_minsum_avx2(const std::uint16_t* q, const std::uint16_t* rows,
                                                               const std::uint16_t* ids, std::size_t nrows,
                                                               std::size_t row_len) {
  std::uint64_t total = 0;
  const __m256i lo = _mm256_set1_epi32(0xFFFF);
  std::size_t r = 0;
  while (r < nrows) {
    const std::size_t end = std::min(nrows, r + 1024);
    __m256i acc0 = _mm256_setzero_si256(), acc1 = _mm256_setzero_si256();
    for (; r < end; ++r) {
      const std::uint16_t* a = q + ids[r] * row_len;
      const std::uint16_t* b = rows + r * row_len;
      for (std::size_t k = 0; k < row_len; k += 16) {
        const __m256i m = _mm256_min_epu16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + k)),
                                           _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + k)));
        acc0 = _mm256_add_epi32(acc0, _mm256_and_si256(m, lo));
        acc1 = _mm256_add_epi32(acc1, _mm256_srli_epi32(m, 16));
      }
    }
    alignas(32) std::uint32_t lanes[16];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), acc0);
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes + 8), acc1);
    for (std::uint32_t v : lanes) total += v;
  }
  return total;
}
#endif

using RowsMinSumFn = std::uint64_t (*)(const std::uint16_t*, const std::uint16_t*, const std::uint16_t*, std::size_t,
                                       std::size_t);

RowsMinSumFn resolve_rows_minsum() {
#if INSPIRE_X86
  if (cpu_features().avx2) return rows_minsum_avx2;
  if (cpu_features().sse41) return rows_minsum_sse41;
#endif
  return rows_minsum_scalar;
}

const RowsMinSumFn g_rows_minsum = resolve_rows_minsum();

// ---- Blob helpers ----------------------------------------------------------------------------

constexpr std::uint8_t kBlobVersion = 2;  // 2: channel count after the level count (1: none)

void put_u16(std::vector<std::uint8_t>& out, std::uint16_t v) {
  out.push_back(static_cast<std::uint8_t>(v & 0xFF));
  out.push_back(static_cast<std::uint8_t>(v >> 8));
}
void put_u32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) out.push_back(static_cast<std::uint8_t>((v >> (8 * k)) & 0xFF));
}

struct Reader {
  const std::uint8_t* p;
  std::size_t n, pos = 0;
  void need(std::size_t k) const {
    if (pos + k > n || pos + k < pos)
      throw InputError("signature blob: truncated (" + std::to_string(n) + " bytes)");
  }
  std::uint8_t u8() { need(1); return p[pos++]; }
  std::uint16_t u16() {
    need(2);
    const std::uint16_t v = static_cast<std::uint16_t>(p[pos] | (p[pos + 1] << 8));
    pos += 2;
    return v;
  }
  std::uint32_t u32() {
    need(4);
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) v |= static_cast<std::uint32_t>(p[pos + static_cast<std::size_t>(k)]) << (8 * k);
    pos += 4;
    return v;
  }
};

float level_cap(HistogramLayout layout, float base_cap, int level) {
  const double c = static_cast<double>(base_cap) * std::ldexp(1.0, dims_of(layout) * level);
  return static_cast<float>(std::min(1.0, c));
}

}  // namespace

// ---- Layout ------------------------------------------------------------------------------------

std::size_t histogram_level_size(HistogramLayout layout, int res) {
  const std::size_t r = static_cast<std::size_t>(std::max(res, 0));
  return layout == HistogramLayout::kSymmetricCube ? r * (r + 1) / 2 * r : r;
}

int symmetric_row_index(int a, int b, int res) {
  if (a > b) std::swap(a, b);
  return a * res - a * (a - 1) / 2 + (b - a);
}

HistogramPyramid make_pyramid(HistogramLayout layout, int base_bins, std::vector<float> level0, int channels) {
  check_layout(layout, base_bins, "histogram pyramid");
  check_channels(channels, "histogram pyramid");
  const std::size_t C = static_cast<std::size_t>(channels);
  if (level0.size() != C * histogram_level_size(layout, base_bins))
    throw InputError("histogram pyramid: level 0 has " + std::to_string(level0.size()) + " values, expected " +
                     std::to_string(C * histogram_level_size(layout, base_bins)));
  double total = 0;
  for (float v : level0) {
    if (!std::isfinite(v) || v < 0) throw InputError("histogram pyramid: negative or non-finite bin value");
    total += v;
  }
  if (!(total > 0)) throw InputError("histogram pyramid: zero total mass");
  const float inv = static_cast<float>(1.0 / total);
  for (float& v : level0) v *= inv;

  HistogramPyramid p;
  p.layout = layout;
  p.base_bins = base_bins;
  p.channels = channels;
  const int levels = log2_int(base_bins) + 1;
  p.levels.reserve(static_cast<std::size_t>(levels));
  p.levels.push_back(std::move(level0));
  for (int l = 1; l < levels; ++l) {
    const int fr = base_bins >> (l - 1), cr = fr / 2;
    const std::size_t fsize = histogram_level_size(layout, fr), csize = histogram_level_size(layout, cr);
    std::vector<float> c(C * csize, 0.0f);
    for (std::size_t ch = 0; ch < C; ++ch) {
      const float* f = p.levels.back().data() + ch * fsize;
      float* cc = c.data() + ch * csize;
      if (layout == HistogramLayout::kLine) {
        for (int k = 0; k < cr; ++k) cc[k] = f[2 * static_cast<std::size_t>(k)] + f[2 * static_cast<std::size_t>(k) + 1];
      } else {
        // Folded rows coarsen exactly: fine row (a <= b) lands in coarse row (a/2 <= b/2).
        for (int a = 0; a < fr; ++a)
          for (int b = a; b < fr; ++b) {
            const float* fin = f + static_cast<std::size_t>(symmetric_row_index(a, b, fr)) * static_cast<std::size_t>(fr);
            float* co = cc + static_cast<std::size_t>(symmetric_row_index(a / 2, b / 2, cr)) * static_cast<std::size_t>(cr);
            for (int d = 0; d < cr; ++d) co[d] += fin[2 * d] + fin[2 * d + 1];
          }
      }
    }
    p.levels.push_back(std::move(c));
  }
  return p;
}

// ---- Float similarity --------------------------------------------------------------------------

std::vector<float> grauman_darrell_weights(int levels, float attenuation) {
  std::vector<float> w(static_cast<std::size_t>(std::max(levels, 0)));
  for (int l = 0; l < levels; ++l) {
    const float al = std::pow(attenuation, static_cast<float>(l));
    w[static_cast<std::size_t>(l)] = (l + 1 < levels) ? (1.0f - attenuation) * al : al;
  }
  return w;
}

std::vector<float> pyramid_level_weights(int levels, const PyramidMatchOptions& options) {
  std::vector<float> w(static_cast<std::size_t>(std::max(levels, 0)), 0.0f);
  if (!options.level_weights.empty()) {
    for (int l = 0; l < levels && l < static_cast<int>(options.level_weights.size()); ++l)
      w[static_cast<std::size_t>(l)] = options.level_weights[static_cast<std::size_t>(l)];
  } else {
    if (!std::isfinite(options.attenuation) || options.attenuation < 0)
      throw InputError("pyramid match: attenuation must be a finite non-negative number");
    float a = 1.0f;
    for (int l = 0; l < levels; ++l, a *= options.attenuation) w[static_cast<std::size_t>(l)] = a;
  }
  double sum = 0;
  for (float v : w) {
    if (!std::isfinite(v) || v < 0) throw InputError("pyramid match: level weights must be finite and >= 0");
    sum += v;
  }
  if (!(sum > 0)) throw InputError("pyramid match: all level weights are zero");
  return w;
}

float histogram_intersection(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) throw InputError("histogram intersection: histograms of different sizes");
  double s = 0, ta = 0, tb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    s += std::min(a[i], b[i]);
    ta += a[i];
    tb += b[i];
  }
  const double m = std::max(ta, tb);
  return m > 0 ? static_cast<float>(std::min(1.0, s / m)) : 0.0f;
}

float pyramid_similarity(const HistogramPyramid& a, const HistogramPyramid& b, const PyramidMatchOptions& options) {
  if (a.layout != b.layout || a.base_bins != b.base_bins || a.channels != b.channels ||
      a.levels.size() != b.levels.size() || a.empty())
    throw InputError("pyramid similarity: pyramids of different layouts, resolutions or channel counts (or empty)");
  const std::vector<float> w = pyramid_level_weights(a.num_levels(), options);
  double s = 0, ws = 0;
  for (std::size_t l = 0; l < w.size(); ++l) {
    ws += w[l];
    if (w[l] > 0) s += w[l] * histogram_intersection(a.levels[l], b.levels[l]);
  }
  return static_cast<float>(std::clamp(s / ws, 0.0, 1.0));
}

// ---- Signature ---------------------------------------------------------------------------------

void Signature::init_layout(HistogramLayout layout, int base_bins, int levels, int channels) {
  layout_ = layout;
  base_bins_ = base_bins;
  levels_ = levels;
  channels_ = channels;
  offset_.assign(static_cast<std::size_t>(levels), 0);
  size_.assign(static_cast<std::size_t>(levels), 0);
  std::size_t off = 0;
  for (int l = 0; l < levels; ++l) {
    offset_[static_cast<std::size_t>(l)] = off;
    size_[static_cast<std::size_t>(l)] = static_cast<std::size_t>(channels) * histogram_level_size(layout, base_bins >> l);
    off += round_up(size_[static_cast<std::size_t>(l)], kPad);
  }
  data_.assign(off, 0);
  total_.assign(static_cast<std::size_t>(levels), 0);
  scale_.assign(static_cast<std::size_t>(levels), 0.0f);
}

void Signature::compute_totals() {
  for (int l = 0; l < levels_; ++l) {
    std::uint64_t t = 0;
    const std::uint16_t* p = data_.data() + level_offset(l);
    for (std::size_t i = 0; i < level_size(l); ++i) t += p[i];
    total_[static_cast<std::size_t>(l)] = static_cast<std::uint32_t>(std::min<std::uint64_t>(t, 0xFFFFFFFFu));
  }
}

std::size_t Signature::level_padded_size(int l) const { return round_up(level_size(l), kPad); }

bool Signature::compatible(const Signature& o) const {
  return layout_ == o.layout_ && base_bins_ == o.base_bins_ && levels_ == o.levels_ && channels_ == o.channels_ &&
         scale_ == o.scale_;
}

Signature Signature::quantize(const HistogramPyramid& pyramid, const QuantizeOptions& options) {
  if (pyramid.empty()) throw InputError("signature: empty histogram pyramid");
  check_layout(pyramid.layout, pyramid.base_bins, "signature");
  check_channels(pyramid.channels, "signature");
  const int levels = log2_int(pyramid.base_bins) + 1;
  if (pyramid.num_levels() != levels) throw InputError("signature: pyramid has the wrong number of levels");
  float cap0 = options.base_cap;
  if (!(cap0 > 0)) cap0 = pyramid.layout == HistogramLayout::kSymmetricCube ? 0.125f : 0.25f;
  if (!std::isfinite(cap0)) throw InputError("signature: quantization cap must be finite");
  Signature s;
  s.init_layout(pyramid.layout, pyramid.base_bins, levels, pyramid.channels);
  for (int l = 0; l < levels; ++l) {
    const std::vector<float>& src = pyramid.levels[static_cast<std::size_t>(l)];
    if (src.size() != s.level_size(l)) throw InputError("signature: pyramid level of the wrong size");
    const float scale = 65535.0f / level_cap(pyramid.layout, cap0, l);
    s.scale_[static_cast<std::size_t>(l)] = scale;
    std::uint16_t* dst = s.data_.data() + s.level_offset(l);
    for (std::size_t i = 0; i < src.size(); ++i) {
      const double q = std::nearbyint(static_cast<double>(src[i]) * scale);
      dst[i] = static_cast<std::uint16_t>(std::clamp(std::isfinite(q) ? q : 0.0, 0.0, 65535.0));
    }
  }
  s.compute_totals();
  return s;
}

HistogramPyramid Signature::dequantize() const {
  HistogramPyramid p;
  p.layout = layout_;
  p.base_bins = base_bins_;
  p.channels = channels_;
  for (int l = 0; l < levels_; ++l) {
    std::vector<float> v(level_size(l));
    const std::uint16_t* src = data_.data() + level_offset(l);
    const double inv = level_total(l) > 0 ? 1.0 / level_total(l) : 0.0;
    for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<float>(src[i] * inv);
    p.levels.push_back(std::move(v));
  }
  return p;
}

std::vector<std::uint8_t> Signature::to_bytes() const {
  if (empty()) throw InputError("signature: cannot serialize an empty signature");
  std::vector<std::uint8_t> out = {'I', 'S', 'G', kBlobVersion, static_cast<std::uint8_t>(layout_),
                                   static_cast<std::uint8_t>(levels_), static_cast<std::uint8_t>(channels_)};
  put_u16(out, static_cast<std::uint16_t>(base_bins_));
  for (int l = 0; l < levels_; ++l) {
    std::uint32_t bits;
    std::memcpy(&bits, &scale_[static_cast<std::size_t>(l)], 4);
    put_u32(out, bits);
  }
  for (int l = 0; l < levels_; ++l) {
    std::size_t rows, row_len;
    level_rows(layout_, base_bins_ >> l, channels_, rows, row_len);
    const std::uint16_t* src = data_.data() + level_offset(l);
    const std::size_t bitmap_at = out.size();
    out.resize(out.size() + (rows + 7) / 8, 0);
    for (std::size_t r = 0; r < rows; ++r) {
      const std::uint16_t* row = src + r * row_len;
      if (std::all_of(row, row + row_len, [](std::uint16_t v) { return v == 0; })) continue;
      out[bitmap_at + r / 8] |= static_cast<std::uint8_t>(1u << (r % 8));
      for (std::size_t k = 0; k < row_len; ++k) put_u16(out, row[k]);
    }
  }
  put_u32(out, fnv1a32(out.data(), out.size()));
  return out;
}

Signature Signature::from_bytes(const std::uint8_t* data, std::size_t size) {
  if (data == nullptr || size < 12) throw InputError("signature blob: too short (" + std::to_string(size) + " bytes)");
  if (data[0] != 'I' || data[1] != 'S' || data[2] != 'G') throw InputError("signature blob: bad magic, not a signature");
  const std::uint8_t version = data[3];
  if (version != kBlobVersion && version != 1)
    throw InputError("signature blob: unsupported version " + std::to_string(version) + " (expected 1 or " +
                     std::to_string(kBlobVersion) + ")");
  std::uint32_t stored_sum = 0;
  for (int k = 0; k < 4; ++k) stored_sum |= static_cast<std::uint32_t>(data[size - 4 + static_cast<std::size_t>(k)]) << (8 * k);
  if (fnv1a32(data, size - 4) != stored_sum) throw InputError("signature blob: checksum mismatch (corrupted)");

  Reader in{data, size - 4, 4};
  const std::uint8_t layout_byte = in.u8();
  if (layout_byte != static_cast<std::uint8_t>(HistogramLayout::kLine) &&
      layout_byte != static_cast<std::uint8_t>(HistogramLayout::kSymmetricCube))
    throw InputError("signature blob: unknown layout " + std::to_string(layout_byte));
  const HistogramLayout layout = static_cast<HistogramLayout>(layout_byte);
  const int levels = in.u8();
  const int channels = version >= 2 ? in.u8() : 1;
  const int base = in.u16();
  check_layout(layout, base, "signature blob");
  check_channels(channels, "signature blob");
  if (levels != log2_int(base) + 1)
    throw InputError("signature blob: " + std::to_string(levels) + " levels for base resolution " + std::to_string(base));
  Signature s;
  s.init_layout(layout, base, levels, channels);
  for (int l = 0; l < levels; ++l) {
    const std::uint32_t bits = in.u32();
    float f;
    std::memcpy(&f, &bits, 4);
    if (!std::isfinite(f) || f < 1.0f) throw InputError("signature blob: bad scale at level " + std::to_string(l));
    s.scale_[static_cast<std::size_t>(l)] = f;
  }
  for (int l = 0; l < levels; ++l) {
    std::size_t rows, row_len;
    level_rows(layout, base >> l, channels, rows, row_len);
    const std::size_t nbytes = (rows + 7) / 8;
    in.need(nbytes);
    const std::uint8_t* bitmap = data + in.pos;
    in.pos += nbytes;
    if (rows % 8 != 0 && (bitmap[nbytes - 1] >> (rows % 8)) != 0)
      throw InputError("signature blob: stray bits in the row bitmap of level " + std::to_string(l));
    std::uint16_t* dst = s.data_.data() + s.level_offset(l);
    for (std::size_t r = 0; r < rows; ++r) {
      if (!(bitmap[r / 8] & (1u << (r % 8)))) continue;
      for (std::size_t k = 0; k < row_len; ++k) dst[r * row_len + k] = in.u16();
    }
  }
  if (in.pos != in.n)
    throw InputError("signature blob: " + std::to_string(in.n - in.pos) + " unexpected trailing bytes");
  s.compute_totals();
  for (int l = 0; l < levels; ++l)
    if (s.level_total(l) == 0) throw InputError("signature blob: level " + std::to_string(l) + " is empty");
  return s;
}

float signature_similarity(const Signature& a, const Signature& b, const PyramidMatchOptions& options) {
  if (a.empty() || b.empty() || !a.compatible(b))
    throw InputError("signature similarity: signatures of different layouts, resolutions or scales (or empty)");
  const std::vector<float> w = pyramid_level_weights(a.num_levels(), options);
  double s = 0, ws = 0;
  for (int l = 0; l < a.num_levels(); ++l) {
    const float wl = w[static_cast<std::size_t>(l)];
    ws += wl;
    if (wl <= 0) continue;
    const std::uint32_t m = std::max(a.level_total(l), b.level_total(l));
    if (m == 0) continue;
    const std::uint64_t inter = g_minsum(a.data() + a.level_offset(l), b.data() + b.level_offset(l), a.level_padded_size(l));
    s += wl * (static_cast<double>(inter) / m);
  }
  return static_cast<float>(std::clamp(s / ws, 0.0, 1.0));
}

// ---- SignatureIndex ----------------------------------------------------------------------------

namespace {
// 64-byte aligned uint16 buffer that grows geometrically.
class AlignedBuffer {
 public:
  AlignedBuffer() = default;
  AlignedBuffer(const AlignedBuffer&) = delete;
  AlignedBuffer& operator=(const AlignedBuffer&) = delete;
  ~AlignedBuffer() { release(); }
  std::uint16_t* data() { return p_; }
  const std::uint16_t* data() const { return p_; }
  std::size_t size() const { return n_; }
  void append(const std::uint16_t* src, std::size_t k) {
    if (n_ + k > cap_) reallocate(std::max(n_ + k, cap_ * 2));
    std::memcpy(p_ + n_, src, k * sizeof(std::uint16_t));
    n_ += k;
  }
  void shrink() {
    if (cap_ > n_) reallocate(n_);
  }

 private:
  void reallocate(std::size_t cap) {
    std::uint16_t* q = nullptr;
    if (cap > 0) {
      q = static_cast<std::uint16_t*>(::operator new(cap * sizeof(std::uint16_t), std::align_val_t{64}));
      if (n_) std::memcpy(q, p_, n_ * sizeof(std::uint16_t));
    }
    release();
    p_ = q;
    cap_ = cap;
  }
  void release() {
    if (p_) ::operator delete(p_, std::align_val_t{64});
    p_ = nullptr;
  }
  std::uint16_t* p_ = nullptr;
  std::size_t n_ = 0, cap_ = 0;
};
}  // namespace

// Storage: one record per signature in a 64-byte aligned pool. The coarse levels are stored
// dense (padded as in Signature); cube levels of resolution >= 16 are stored row-sparse: only
// their non-zero rows (of `res` values), with the row ids in a side array. Real D3 histograms are
// sparse (on 12 LPSB shapes about 5% of the 32^3 level's bins are non-zero), so a record is a
// few KB instead of 39 KB and a scan of 1,193 records stays in cache. Zero rows contribute
// min(q, 0) = 0, so the sums are exactly those of the dense compare.
struct SignatureIndex::Impl {
  struct Level {
    bool sparse = false;
    std::size_t dense_offset = 0;  // dense levels: offset inside the record
    std::size_t n = 0;             // dense: padded size; sparse: row length
    std::size_t rows = 0;          // sparse: rows in the level
  };
  Signature prototype;                   // first signature added: layout, offsets, scales
  std::vector<Level> plan;               // per level
  std::size_t dense_size = 0;            // dense part of a record (values)
  AlignedBuffer pool;                    // records
  std::vector<std::size_t> offset;       // per record: start in pool
  std::vector<std::uint32_t> nrows;      // per record and level: stored rows (sparse levels)
  std::vector<std::size_t> ids_offset;   // per record: start in ids
  std::vector<std::uint16_t> ids;        // row ids of the sparse levels' stored rows
  std::vector<std::uint32_t> totals;     // per record and level
  int count = 0;
  bool committed = false;

  void make_plan(const Signature& s) {
    plan.assign(static_cast<std::size_t>(s.num_levels()), Level{});
    dense_size = 0;
    for (int l = 0; l < s.num_levels(); ++l) {
      Level& L = plan[static_cast<std::size_t>(l)];
      const int res = s.base_bins() >> l;
      const std::size_t rows = static_cast<std::size_t>(s.channels()) * static_cast<std::size_t>(res) *
                               static_cast<std::size_t>(res + 1) / 2;
      if (s.layout() == HistogramLayout::kSymmetricCube && res >= 16 && res % 16 == 0 && rows <= 65536) {
        L.sparse = true;  // row ids are uint16
        L.n = static_cast<std::size_t>(res);
        L.rows = rows;
      } else {
        L.dense_offset = dense_size;
        L.n = s.level_padded_size(l);
        dense_size += L.n;
      }
    }
  }
};

SignatureIndex::SignatureIndex() : impl_(std::make_unique<Impl>()) {}
SignatureIndex::~SignatureIndex() = default;
SignatureIndex::SignatureIndex(SignatureIndex&&) noexcept = default;
SignatureIndex& SignatureIndex::operator=(SignatureIndex&&) noexcept = default;

int SignatureIndex::add(const Signature& s) {
  Impl& m = *impl_;
  if (m.committed) throw std::logic_error("SignatureIndex::add after commit");
  if (s.empty()) throw InputError("signature index: cannot add an empty signature");
  if (m.count == 0) {
    m.prototype = s;
    m.make_plan(s);
  } else if (!m.prototype.compatible(s)) {
    throw InputError("signature index: signature " + std::to_string(m.count) +
                     " has a different layout, resolution or scale than the others");
  }
  m.offset.push_back(m.pool.size());
  m.ids_offset.push_back(m.ids.size());
  std::vector<std::uint16_t> rec(m.dense_size, 0);
  for (int l = 0; l < s.num_levels(); ++l) {
    const Impl::Level& L = m.plan[static_cast<std::size_t>(l)];
    if (!L.sparse) std::memcpy(rec.data() + L.dense_offset, s.data() + s.level_offset(l), L.n * sizeof(std::uint16_t));
  }
  for (int l = 0; l < s.num_levels(); ++l) {
    const Impl::Level& L = m.plan[static_cast<std::size_t>(l)];
    std::uint32_t kept = 0;
    if (L.sparse) {
      const std::uint16_t* src = s.data() + s.level_offset(l);
      for (std::size_t r = 0; r < L.rows; ++r) {
        const std::uint16_t* row = src + r * L.n;
        if (std::all_of(row, row + L.n, [](std::uint16_t v) { return v == 0; })) continue;
        rec.insert(rec.end(), row, row + L.n);
        m.ids.push_back(static_cast<std::uint16_t>(r));
        ++kept;
      }
    }
    m.nrows.push_back(kept);
    m.totals.push_back(s.level_total(l));
  }
  rec.resize(round_up(rec.size(), kPad), 0);  // keep every record 64-byte aligned
  m.pool.append(rec.data(), rec.size());
  return m.count++;
}

void SignatureIndex::commit() {
  Impl& m = *impl_;
  m.pool.shrink();
  m.totals.shrink_to_fit();
  m.ids.shrink_to_fit();
  m.committed = true;
}

bool SignatureIndex::committed() const { return impl_->committed; }
int SignatureIndex::size() const { return impl_->count; }

std::size_t SignatureIndex::memory_bytes() const {
  const Impl& m = *impl_;
  return m.pool.size() * sizeof(std::uint16_t) + m.ids.size() * sizeof(std::uint16_t) +
         m.totals.size() * sizeof(std::uint32_t) + m.nrows.size() * sizeof(std::uint32_t) +
         (m.offset.size() + m.ids_offset.size()) * sizeof(std::size_t);
}

std::vector<float> SignatureIndex::scan(const Signature& query, const PyramidMatchOptions& options) const {
  std::vector<float> out(static_cast<std::size_t>(impl_->count));
  scan(query, out.data(), options);
  return out;
}

void SignatureIndex::scan(const Signature& query, float* out, const PyramidMatchOptions& options) const {
  const Impl& m = *impl_;
  if (!m.committed) throw std::logic_error("SignatureIndex::scan before commit");
  if (m.count == 0) return;
  if (query.empty() || !m.prototype.compatible(query))
    throw InputError("signature index: query signature has a different layout, resolution or scale than the index");
  const int levels = query.num_levels();
  const std::vector<float> w = pyramid_level_weights(levels, options);
  double ws = 0;
  for (float v : w) ws += v;
  std::vector<double> wn(w.size());
  for (std::size_t l = 0; l < w.size(); ++l) wn[l] = w[l] / ws;
  const std::uint16_t* q = query.data();
  const MinSumFn minsum = g_minsum;
  const RowsMinSumFn rows_minsum = g_rows_minsum;
  const std::size_t L = static_cast<std::size_t>(levels);
  for (int r = 0; r < m.count; ++r) {
    const std::size_t ri = static_cast<std::size_t>(r);
    const std::uint16_t* rec = m.pool.data() + m.offset[ri];
    const std::uint16_t* rows = rec + m.dense_size;
    const std::uint16_t* ids = m.ids.data() + m.ids_offset[ri];
    const std::uint32_t* tot = m.totals.data() + ri * L;
    const std::uint32_t* nr = m.nrows.data() + ri * L;
    double s = 0;
    for (std::size_t l = 0; l < L; ++l) {
      const Impl::Level& lv = m.plan[l];
      std::uint64_t inter = 0;
      if (lv.sparse) {
        if (wn[l] > 0) inter = rows_minsum(q + query.level_offset(static_cast<int>(l)), rows, ids, nr[l], lv.n);
        rows += static_cast<std::size_t>(nr[l]) * lv.n;
        ids += nr[l];
      } else if (wn[l] > 0) {
        inter = minsum(q + query.level_offset(static_cast<int>(l)), rec + lv.dense_offset, lv.n);
      }
      const std::uint32_t mt = std::max(query.level_total(static_cast<int>(l)), tot[l]);
      if (wn[l] > 0 && mt > 0) s += wn[l] * static_cast<double>(inter) / mt;
    }
    out[r] = static_cast<float>(std::clamp(s, 0.0, 1.0));
  }
}

// ---- Gaussian splat ----------------------------------------------------------------------------

double gaussian_sigma_for_own_bin_mass(double own_bin_mass) {
  if (!(own_bin_mass > 0 && own_bin_mass < 1))
    throw InputError("gaussian splat: own-bin mass must be in (0, 1), got " + std::to_string(own_bin_mass));
  // Mass within +-0.5 bin of the mean is erf(0.5 / (sigma sqrt 2)), decreasing in sigma: bisect.
  double lo = 1e-6, hi = 1e3;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (std::erf(0.5 / (mid * std::sqrt(2.0))) > own_bin_mass) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

int gaussian_splat(double position, double sigma, int radius, int bins, double* weights) {
  radius = std::max(radius, 0);
  const int n = 2 * radius + 1;
  position = std::clamp(position, 0.0, std::nextafter(static_cast<double>(bins), 0.0));
  const int centre = std::min(static_cast<int>(position), bins - 1);
  const int first = centre - radius;
  for (int k = 0; k < n; ++k) weights[k] = 0;
  if (!(sigma > 0)) {
    weights[radius] = 1;
    return first;
  }
  const double inv = 1.0 / (sigma * std::sqrt(2.0));
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    const int bin = first + k;
    if (bin < 0 || bin >= bins) continue;
    const double w = 0.5 * (std::erf((bin + 1 - position) * inv) - std::erf((bin - position) * inv));
    weights[k] = w;
    sum += w;
  }
  if (sum > 0)
    for (int k = 0; k < n; ++k) weights[k] /= sum;
  else
    weights[radius] = 1;
  return first;
}

}  // namespace inspire
