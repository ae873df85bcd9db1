// Local signatures of surface samples: a spin image (global context) and a histogram of nearby
// samples by SDF value and distance (local shape), each with its pyramid of halved
// resolutions; their compact storage; and the correspondence of two samples.
//
// Paper: Chaudhuri & Koltun 2010, section 3.2: for a sample p of shape P, a 32 x 32 spin image
// S_P(p) [Johnson 1997] and a 2D histogram D_P(p) of the samples within a neighbourhood of p by
// (SDF, distance to p); cor(p, q) = sim(S_P(p), S_Q(q)) * sim(D_P(p), D_Q(q)), sim = histogram
// intersection per pyramid level, summed with weights attenuation^l (section 2). The pyramid
// match is the same definition as the global D3 compare (descriptors/histogram_pyramid.h:
// levels down to resolution 1, weights attenuation^l normalized to sum 1, intersection of each
// level divided by its mass); that header has no 2D layout, so the 2D version lives in
// local_signature.cpp.
//
// Normal orientation. Spin images need the sign of the normal (flipping it mirrors the image
// in beta), and on polygon soups the file's face orientation is unreliable. With
// NormalOrientation::kAuto every normal is turned to point out of the shape using the samples
// alone, so the signatures are invariant to flipped faces (see orient_normals).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/mesh.h"

namespace inspire {

enum class NormalOrientation : std::uint8_t {
  kAsGiven = 0,  // trust SampleSet::N (e.g. normals already oriented by the SDF step)
  kAuto = 1,     // orient outward from the samples (orient_normals), ignoring the file's sign
};

struct LocalSignatureOptions {
  int spin_bins = 32;                  // spin image resolution per axis (paper: 32 x 32), power of 2
  float spin_extent = 1.7320508f;      // alpha in [0, e], beta in [-e, e]; sqrt(3) spans the unit cube
  int sdf_bins = 16;                   // SDF axis of the SDF-distance histogram, power of 2
  int dist_bins = 16;                  // distance axis of the SDF-distance histogram, power of 2
  // Neighbourhood radius of the SDF-distance histogram (unit cube).
  // Measured: see docs/experiments/descriptors.md#local-signature-radius.
  float radius = 0.15f;
  float sdf_max = 0.5f;                // SDF axis covers [0, sdf_max] (larger values clamp to the last bin)
  float attenuation = 0.5f;            // pyramid match: weight of level l is attenuation^l (as D3)
  NormalOrientation orientation = NormalOrientation::kAuto;  // how the spin image's normal is signed
  int threads = 0;                     // 0: TBB's default concurrency; 1: run on the calling thread
};

// Allocator of the signature rows: blocks of 4 MB and more are aligned to 2 MB and marked for
// transparent huge pages (where the kernel offers them on request), so the first touch of a
// 3000-sample set (10 MB) takes 5 page faults instead of 2500 (what that saved:
// docs/experiments/descriptors.md#signature-row-allocator-huge-pages).
struct SignatureRowAllocator {
  using value_type = std::uint16_t;
  template <class U>
  struct rebind {  // only ever rebound to its own value type (std::vector<std::uint16_t>)
    using other = SignatureRowAllocator;
  };
  SignatureRowAllocator() = default;
  std::uint16_t* allocate(std::size_t n);
  void deallocate(std::uint16_t* p, std::size_t n) noexcept;
  bool operator==(const SignatureRowAllocator&) const = default;
};

// The local signatures of all N samples of one shape, quantized. A value type that owns its
// arrays; safe for concurrent reads, not for concurrent mutation.
//
// In memory every sample is one row of uint16 mass counts at the fixed scale kQuant (each
// pyramid level of each histogram sums to exactly kQuant): the spin pyramid (levels of
// resolution spin_bins, spin_bins/2, ..., 2; the constant 1 x 1 level is implicit) followed by
// the SDF-distance pyramid, each part zero-padded to a multiple of 32 values for SIMD.
// Row-major histograms: spin row = beta bin (low beta first), column = alpha bin; SDF-distance
// row = SDF bin, column = distance bin.
class LocalSignatures {
 public:
  static constexpr int kQuant = 32000;  // counts per unit mass (fits int16 for SIMD madd)

  // Parameters that must match for two signature sets to be compared.
  struct Layout {
    int spin_bins = 0, sdf_bins = 0, dist_bins = 0;
    float spin_extent = 0, radius = 0, sdf_max = 0, attenuation = 0;
    bool operator==(const Layout&) const = default;
  };

  LocalSignatures() = default;
  // Empty signatures (n rows of zeros) with the given layout; throws InputError for a bad
  // layout (bins not powers of two in [2, 256], extents not positive, attenuation not in (0, 1]).
  LocalSignatures(const Layout& layout, int n);

  int size() const { return n_; }
  bool empty() const { return n_ == 0; }
  const Layout& layout() const { return layout_; }
  bool compatible(const LocalSignatures& other) const { return layout_ == other.layout_; }

  // Row access: stride() uint16 per sample; the spin part starts at 0, the SDF-distance part
  // at spin_padded(). Each part's levels are stored contiguously, finest first.
  std::size_t stride() const { return stride_; }
  std::size_t spin_padded() const { return spin_padded_; }
  std::size_t hist_padded() const { return stride_ - spin_padded_; }
  const std::uint16_t* row(int i) const { return data_.data() + static_cast<std::size_t>(i) * stride_; }
  std::uint16_t* mutable_row(int i) { return data_.data() + static_cast<std::size_t>(i) * stride_; }
  // Per-value int16 weights of the pyramid match (stride() values, zero on padding), and the
  // sum of all level weights including the implicit 1 x 1 level, per part.
  const std::int16_t* weights() const { return weights_.data(); }
  std::int32_t spin_weight_total() const { return spin_wtotal_; }
  std::int32_t hist_weight_total() const { return hist_wtotal_; }
  std::int32_t spin_weight_top() const { return spin_wtop_; }  // weight of the implicit 1 x 1 level
  std::int32_t hist_weight_top() const { return hist_wtop_; }

  // Base-level (finest) histograms of sample i as floats of mass 1: spin_bins^2 values and
  // sdf_bins * dist_bins values.
  std::vector<float> spin_image(int i) const;
  std::vector<float> sdf_distance_histogram(int i) const;

  // Sets sample i from base-level float histograms (any positive mass; renormalized), builds
  // the coarser levels. Throws InputError for a wrong size, a negative or non-finite value,
  // or zero mass.
  void set(int i, const float* spin_image, const float* sdf_distance_histogram);
  // Mirrors sample i's spin image in beta (the effect of flipping its normal).
  void flip_spin(int i);

  // Compact bytes for the library store (see local_signature.cpp for the format: base levels
  // only, 8-bit square-root-companded with a per-histogram scale, zero runs elided, a
  // checksum). About 1.1-1.6 MB for 3000 samples at default settings.
  std::vector<std::uint8_t> to_bytes() const;
  // Parses to_bytes() output. Throws InputError naming the problem for a truncated,
  // corrupted, wrong-version or inconsistent blob.
  static LocalSignatures from_bytes(const std::uint8_t* data, std::size_t size);
  static LocalSignatures from_bytes(const std::vector<std::uint8_t>& blob) {
    return from_bytes(blob.data(), blob.size());
  }

  // Bytes held in memory (the rows).
  std::size_t memory_bytes() const { return data_.size() * sizeof(std::uint16_t); }

 private:
  void build_levels(std::uint16_t* row) const;

  Layout layout_;
  int n_ = 0;
  std::size_t stride_ = 0, spin_padded_ = 0;
  std::vector<std::uint16_t, SignatureRowAllocator> data_;
  std::vector<std::int16_t> weights_;
  std::int32_t spin_wtotal_ = 0, hist_wtotal_ = 0, spin_wtop_ = 0, hist_wtop_ = 0;
};

struct LocalSignatureResult {
  LocalSignatures signatures;           // one row per sample, in sample order
  std::vector<std::int8_t> normal_sign; // N entries: +1 / -1, the sign applied to SampleSet::N
                                        // (all +1 with kAsGiven)
};

// Local signatures of every sample. Input: samples with P (N by 3, unit cube), N (unit normals,
// any sign), sdf (N values in [0, 1]). O(N^2): every sample maps every other sample into its
// spin image (timings: bench/local_signature_bench.cpp, docs/experiments/descriptors.md).
// Throws InputError when sdf does not have N entries, a value is not finite, or the options are
// bad. N == 0 gives empty signatures.
LocalSignatureResult compute_local_signatures(const SampleSet& samples, const LocalSignatureOptions& options = {});

// Local signatures of the samples listed in `sources` only (row r for sample sources[r], which
// may repeat), each made from all of `samples` as compute_local_signatures makes it: the same
// rows as that function's for those samples (with kAuto the normals are oriented over all
// samples; normal_sign then has one entry per source). O(N * sources.size()), plus O(N^2) for
// kAuto. Throws InputError as compute_local_signatures does, and for a source out of range.
LocalSignatureResult compute_local_signatures_of(const SampleSet& samples, const std::vector<int>& sources,
                                                 const LocalSignatureOptions& options = {});

// Outward orientation of sample normals from the samples alone (no mesh, no face order):
// for each sample, the samples inside a thin cylinder around its normal line are grouped
// into surface crossings on each side; on a closed surface the inward side crosses an odd
// number of times and the outward side an even number (so the side with fewer crossings is
// outward when parity is inconclusive, and the side away from the centroid when both are
// equal). Individual votes are then reconciled over nearby, nearly coplanar samples whose
// relative normal sign is known (Hoppe 1992-style propagation, as a few rounds of weighted
// voting so a confident vote is not overruled by one neighbour). Returns N signs (+1 keeps
// N[i], -1 flips it). O(N^2).
std::vector<std::int8_t> orient_normals(const SampleSet& samples, int threads = 0);

// Similarity of two samples' signatures (i of a, j of b), each in [0, 1], 1 when identical.
struct SignaturePairSimilarity {
  float spin = 0;  // pyramid match of the spin images
  float hist = 0;  // pyramid match of the SDF-distance histograms
  float cor() const { return spin * hist; }
};
// Precondition: a.compatible(b), indices in range (not checked: this is the inner loop).
// SIMD (AVX-512BW or AVX2 picked at run time).
SignaturePairSimilarity signature_similarity(const LocalSignatures& a, int i, const LocalSignatures& b, int j);
// cor(p, q) = sim(spin) * sim(SDF-distance) of sample i of a and sample j of b.
inline float correspondence(const LocalSignatures& a, int i, const LocalSignatures& b, int j) {
  return signature_similarity(a, i, b, j).cor();
}

// Reference float pyramid match of two 2D histograms (rows x cols, row-major, powers of two,
// each of positive mass): levels halve both axes down to 1 x 1 (an axis stops at 1), level l
// weighs attenuation^l, the intersection of a level is sum(min) / max(mass a, mass b), the
// result is the weighted mean over levels. For tests and one-off use.
float pyramid_match_2d(const float* a, const float* b, int rows, int cols, float attenuation = 0.5f);

}  // namespace inspire
