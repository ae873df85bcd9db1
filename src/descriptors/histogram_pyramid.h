// Histogram pyramids (the global shape signatures D3 and D2), their compact quantized storage,
// byte serialization, and the pyramid-match similarity used to rank a library.
//
// Paper: Chaudhuri & Koltun 2010, section 2: histogram intersection kernel (Swain & Ballard
// 1991) per level of a pyramid of halved resolutions, summed with exponential attenuation for
// the coarser levels (pyramid match kernel, Grauman & Darrell 2007).
//
// Two layouts:
//  - kLine: a 1D histogram of `res` bins (D2).
//  - kSymmetricCube: a res x res x res histogram H[a][b][d] that is symmetric in its first two
//    axes (H[a][b][d] == H[b][a][d], the two SDF axes of D3). It is stored folded: one row of
//    `res` bins (the third axis) per unordered pair a <= b, rows ordered (0,0), (0,1), ...,
//    (0,res-1), (1,1), ...; the row a < b holds H[a][b][.] + H[b][a][.]. Folding loses nothing:
//    for symmetric histograms sum(min) over the full cube equals sum(min) over the folded rows,
//    and the folded rows coarsen exactly like the full cube (see make_pyramid).
// Level 0 is the finest (res = base_bins); level l has res = base_bins / 2^l; the last level
// has res 1. Every level sums to 1.
//
// Channels: a pyramid may hold several histograms of the same layout and resolution side by
// side (`channels`, e.g. D3 over several per-sample descriptors). Every level then stores the
// channels one after the other (channel c at offset c * histogram_level_size(layout, res)),
// coarsens each channel on its own, and sums to 1 over all channels; the channels' relative
// masses act as their weights in the intersection (sum of bin-wise minima over all channels).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace inspire {

enum class HistogramLayout : std::uint8_t {
  kLine = 1,            // 1D, res bins
  kSymmetricCube = 3,   // 3D symmetric in axes 0 and 1, stored folded: res*(res+1)/2 rows of res
};

// Number of stored values of one level of resolution `res` in `layout`.
std::size_t histogram_level_size(HistogramLayout layout, int res);
// Index of the folded row of the unordered pair (a, b), 0 <= a, b < res (either order).
int symmetric_row_index(int a, int b, int res);

// A pyramid of float histograms. A value type: owns its arrays, safe for concurrent reads.
struct HistogramPyramid {
  HistogramLayout layout = HistogramLayout::kLine;
  int base_bins = 0;                        // resolution (per axis) of level 0, a power of two
  int channels = 1;                         // histograms per level, stored one after the other
  std::vector<std::vector<float>> levels;   // levels[l]: channels * histogram_level_size(layout,
                                            // base_bins >> l) masses, each level summing to 1
  int num_levels() const { return static_cast<int>(levels.size()); }
  bool empty() const { return levels.empty(); }
};

// Builds the whole pyramid from level 0 (stored layout, `channels` histograms one after the
// other, non-negative, any positive total): normalizes level 0 to mass 1 over all channels
// (their relative masses are kept), then each coarser level sums 2 (kLine) or 2x2x2 (cube)
// blocks of the previous one within each channel, down to resolution 1. Throws InputError when
// base_bins is not a power of two in [1, 4096] (cube: [1, 256]), channels is not in [1, 64],
// the size does not match, a value is negative or not finite, or the total mass is zero.
HistogramPyramid make_pyramid(HistogramLayout layout, int base_bins, std::vector<float> level0,
                              int channels = 1);

// Pyramid match: how levels are combined.
struct PyramidMatchOptions {
  float attenuation = 0.5f;          // weight of level l is attenuation^l (paper: "exponential
                                     // attenuation for higher levels"; 1/2^l as in Grauman &
                                     // Darrell)
  std::vector<float> level_weights;  // explicit per-level weights (level 0 first); overrides
                                     // `attenuation` when non-empty; missing levels weigh 0
};

// Weights of the pyramid match kernel written as Grauman & Darrell's sum of *new* matches,
// sum_l a^l (I_l - I_{l-1}), re-expressed as weights on the level intersections I_l:
// (1 - a) a^l for l < levels-1 and a^(levels-1) for the last. Pass as level_weights.
std::vector<float> grauman_darrell_weights(int levels, float attenuation = 0.5f);

// Per-level weights actually used for `levels` levels (non-negative). Throws InputError when
// they are negative, not finite, or all zero.
std::vector<float> pyramid_level_weights(int levels, const PyramidMatchOptions& options);

// Histogram intersection of one level: sum of bin-wise minima divided by the larger of the two
// masses (so it is in [0, 1] and 1 for identical histograms).
float histogram_intersection(const std::vector<float>& a, const std::vector<float>& b);

// Similarity of two float pyramids: sum_l w_l * intersection_l / sum_l w_l, in [0, 1],
// 1 for identical pyramids, symmetric. Throws InputError when layouts, sizes or channel
// counts differ.
float pyramid_similarity(const HistogramPyramid& a, const HistogramPyramid& b,
                         const PyramidMatchOptions& options = {});

// ---------------------------------------------------------------------------------------------
// Compact quantized signatures: the form stored in the library and scanned per query.

struct QuantizeOptions {
  float base_cap = 0.0f;  // largest bin mass representable at level 0 (larger bins saturate);
                          // <= 0: 1/8 for cubes, 1/4 for lines. Level l's cap is
                          // min(1, base_cap * 2^(dims * l)). The cap fixes a scale shared by
                          // every signature of the library, so bin-wise minima of two
                          // signatures are plain integer minima (a per-signature scale would
                          // not allow that). With the default, a D3 bin is resolved to
                          // 1.9e-6 of the mass; the largest D3 bins measured on LPSB stay
                          // under the cap (docs/experiments/descriptors.md#quantization-cap).
};

// A quantized histogram pyramid: every level is uint16 counts of mass at a fixed per-level
// scale (counts = round(mass * scale), saturating at 65535), stored in one flat array with each
// level padded with zeros to a multiple of 32 values for SIMD. A value type, safe for
// concurrent reads.
class Signature {
 public:
  Signature() = default;

  // Quantizes `pyramid` (not empty). Throws InputError for an empty pyramid or a bad cap.
  static Signature quantize(const HistogramPyramid& pyramid, const QuantizeOptions& options = {});
  // Back to floats (each level normalized to mass 1 again).
  HistogramPyramid dequantize() const;

  // Compact bytes for the library store (little-endian): magic "ISG", version (2), layout,
  // levels, channels, base_bins, per-level scales, then per level a bitmap of non-empty rows
  // (all channels' rows in order) and those rows' uint16 counts, then an FNV-1a checksum. A
  // single-channel 32^3 D3 of the paper is about 5 KB, the default 3-channel 16^3 D3 about
  // 7.5 KB (LPSB means).
  std::vector<std::uint8_t> to_bytes() const;
  // Parses to_bytes() output (and version-1 blobs, which have one channel and no channel
  // byte). Throws InputError naming the problem for a truncated, corrupted, wrong-version or
  // inconsistent blob.
  static Signature from_bytes(const std::uint8_t* data, std::size_t size);
  static Signature from_bytes(const std::vector<std::uint8_t>& blob) {
    return from_bytes(blob.data(), blob.size());
  }

  bool empty() const { return levels_ == 0; }
  HistogramLayout layout() const { return layout_; }
  int base_bins() const { return base_bins_; }
  int num_levels() const { return levels_; }
  int channels() const { return channels_; }
  // Same layout, resolution, channel count and scales: the condition for comparing two
  // signatures.
  bool compatible(const Signature& other) const;

  // Raw access (used by SignatureIndex and tests).
  const std::uint16_t* data() const { return data_.data(); }
  std::size_t padded_size() const { return data_.size(); }          // all levels, padded
  std::size_t level_offset(int l) const { return offset_[static_cast<std::size_t>(l)]; }
  std::size_t level_size(int l) const { return size_[static_cast<std::size_t>(l)]; }     // unpadded, all channels
  std::size_t level_padded_size(int l) const;
  std::uint32_t level_total(int l) const { return total_[static_cast<std::size_t>(l)]; }
  float level_scale(int l) const { return scale_[static_cast<std::size_t>(l)]; }

 private:
  void init_layout(HistogramLayout layout, int base_bins, int levels, int channels);
  void compute_totals();

  HistogramLayout layout_ = HistogramLayout::kLine;
  int base_bins_ = 0;
  int levels_ = 0;
  int channels_ = 1;
  std::vector<std::uint16_t> data_;
  std::vector<std::size_t> offset_, size_;
  std::vector<std::uint32_t> total_;
  std::vector<float> scale_;
};

// Similarity of two quantized signatures, the same formula as pyramid_similarity (the level
// intersection divides by the larger quantized mass), in [0, 1], 1 when identical, symmetric.
// SIMD (SSE4.1, AVX2 when the CPU has it). Throws InputError when not compatible.
float signature_similarity(const Signature& a, const Signature& b,
                           const PyramidMatchOptions& options = {});

// Build-once-query-many store of many compatible signatures in one contiguous array, scanned
// linearly per query. Cube levels of resolution >= 16 are kept row-sparse (only non-zero rows
// of the distance axis, over all channels; dense when a level has more than 65,536 rows), the
// rest dense; results are exactly those of signature_similarity. Owns its array. add() and commit() are not thread-safe; scan() after
// commit() is const and safe to call from several threads at once.
class SignatureIndex {
 public:
  SignatureIndex();
  ~SignatureIndex();
  SignatureIndex(SignatureIndex&&) noexcept;
  SignatureIndex& operator=(SignatureIndex&&) noexcept;

  // Appends a signature and returns its id (0, 1, ...). Throws InputError when it is empty or
  // not compatible with the first one, std::logic_error after commit().
  int add(const Signature& signature);
  // Freezes the index (releases spare capacity). Idempotent.
  void commit();
  bool committed() const;
  int size() const;
  // Bytes held by the stored signatures (row-sparse; see histogram_pyramid.cpp).
  std::size_t memory_bytes() const;

  // Similarity of `query` with every stored signature, in id order; equal to
  // signature_similarity(query, stored[i], options) for each i. An empty index gives an empty
  // vector. Throws InputError when the query is not compatible, std::logic_error before
  // commit().
  std::vector<float> scan(const Signature& query, const PyramidMatchOptions& options = {}) const;
  // Same into a caller buffer of size() floats.
  void scan(const Signature& query, float* out, const PyramidMatchOptions& options = {}) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ---------------------------------------------------------------------------------------------
// Gaussian "bleeding" of binned values (shared by D3 and D2).

// Sigma, in bin widths, of a Gaussian that puts `own_bin_mass` of its mass inside its own bin
// when centred on the bin centre: erf(0.5 / (sigma * sqrt 2)) = own_bin_mass. The paper's rule
// own_bin_mass = 0.5 gives sigma = 0.7413. Throws InputError unless 0 < own_bin_mass < 1.
double gaussian_sigma_for_own_bin_mass(double own_bin_mass);

// Splat of one value at `position` (in bin units: bin k covers [k, k+1)) over the bins within
// `radius` of its bin, restricted to [0, bins): weight of bin k is the Gaussian's integral over
// [k, k+1), renormalized to sum 1 over the bins kept. Writes 2*radius+1 weights for bins
// first, first+1, ... (zero for bins outside [0, bins)) and returns first (may be negative).
// sigma <= 0 puts everything in the value's own bin. position is clamped into [0, bins).
int gaussian_splat(double position, double sigma, int radius, int bins, double* weights);

}  // namespace inspire
