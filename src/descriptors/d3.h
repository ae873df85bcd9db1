// D3 global shape signature: "descriptor-descriptor-distance" histogram of sample pairs.
//
// Paper: Chaudhuri & Koltun 2010, section 2. Over all sample pairs i < j, the triple
// (SDF_i, SDF_j, |p_i - p_j|) is binned into a 32 x 32 x 32 histogram, symmetric in the two
// SDF axes (both orders are counted). Every value is "bled" as a Gaussian per axis whose sigma
// is chosen so that, centred on a bin centre, it keeps half its mass in its own bin
// (sigma = 0.7413 bins), spread over the bins within +-2 of its own and renormalized there.
// The histogram is normalized to mass 1 and extended to a pyramid of halved resolutions
// (32, 16, 8, 4, 2, 1) by summing 2x2x2 blocks; see histogram_pyramid.h for storage and the
// pyramid-match similarity.
//
// Speed: the pair loop only counts pairs in a fine integer grid (each axis cut in
// `*_subbins` sub-bins per bin, so a value is placed within 1/(2*subbins) bin); the Gaussian
// splat is applied afterwards to the grid, separably per axis. With the default 4 sub-bins the
// placement error (<= 1/8 bin, uniform) widens the effective sigma from 0.7413 to 0.745 bins.
// Integer counting makes the result bit-identical whatever the thread count or scheduling.
// 3000 samples (4.5M pairs): about 6 ms on one core of the 2-core dev machine.
#pragma once

#include <cstdint>
#include <vector>

#include "core/mesh.h"
#include "descriptors/histogram_pyramid.h"

namespace inspire {

// What a pair distance is divided by before it is binned on [0, 1] (larger values go to the
// last bin). Leave-one-out retrieval on the 304 LPSB models (3000 samples, shape_diameter
// defaults, pyramid match defaults), NN / first tier: kUnitCubeDiagonal 0.832 / 0.462,
// kMaxPairwise 0.845 / 0.471, kBoundingBoxDiagonal 0.842 / 0.470 (same run, D2: 0.628 / 0.328).
enum class DistanceNormalization {
  kUnitCubeDiagonal,     // sqrt(3): the largest distance in the unit cube (paper's setting:
                         // shapes are normalized to the unit cube, nothing else is said)
  kBoundingBoxDiagonal,  // diagonal of the samples' bounding box (O(N))
  kMaxPairwise,          // the shape's own largest sample-pair distance (exact, O(N^2) pass)
  kFixed,                // D3Options::fixed_max_distance / D2Options::fixed_max_distance
};

struct D3Options {
  int bins = 32;                      // bins per axis (paper: 32), power of two in [2, 128]
  float own_bin_mass = 0.5f;          // Gaussian bleeding: share of a value's mass kept in its own
                                      // bin when centred there (paper: 0.5 -> sigma 0.7413 bins)
  float sigma_bins = 0.0f;            // > 0 overrides own_bin_mass with an explicit sigma (bins)
  int splat_radius = 2;               // bleed into bins within this many of the own bin, [0, 4]
  DistanceNormalization distance_normalization = DistanceNormalization::kUnitCubeDiagonal;
  float fixed_max_distance = 1.7320508f;  // divisor for DistanceNormalization::kFixed
  int sdf_subbins = 4;                // sub-bins per SDF bin of the counting grid, [1, 16]
  int distance_subbins = 4;           // sub-bins per distance bin of the counting grid, [1, 64]
  std::int64_t max_pairs = 0;         // 0: all N(N-1)/2 pairs; else keep each pair with probability
                                      // max_pairs / (N(N-1)/2): systematic sampling over j with a
                                      // seeded random start per row (deterministic). Only pays
                                      // off for N well above 3000: a kept pair costs ~3 ns, a
                                      // pair of the all-pairs SIMD loop ~1.3 ns
  std::uint64_t seed = 1;             // RNG seed for pair subsampling
  bool parallel = true;               // use TBB over the pair loop
};

struct D3Result {
  HistogramPyramid pyramid;    // kSymmetricCube, base_bins = bins, every level of mass 1
  float max_distance = 0;      // the divisor actually used for distances (unit-cube units)
  std::int64_t pairs = 0;      // number of sample pairs counted
};

// Computes the D3 pyramid of `samples`.
// Inputs: samples.P (N by 3, unit-cube coordinates), samples.sdf (N values in [0, 1]; values
// slightly outside are clamped). Throws InputError when N < 2, sdf is missing or of the wrong
// length, a position or SDF value is not finite, an option is out of range, or (all pairs) N
// exceeds 90,000 (use max_pairs).
D3Result compute_d3(const SampleSet& samples, const D3Options& options = {});

// One-shot convenience: compute_d3 then Signature::quantize.
Signature d3_signature(const SampleSet& samples, const D3Options& options = {},
                       const QuantizeOptions& quantize = {});

// The divisor `normalization` gives for points P (N by 3); `fixed` for kFixed. Never 0 (a
// degenerate point set gives 1).
float pair_distance_scale(const MatX3f& P, DistanceNormalization normalization, float fixed);

// Counting core shared with D2: how many sample pairs i < j of P (N by 3) have a distance in
// each of `cells` equal cells over [0, max_distance] (larger distances count in the last
// cell). max_pairs and seed subsample as in D3Options. Writes the number of pairs counted to
// *pairs when given. Throws InputError for cells < 1, max_distance <= 0, non-finite P.
std::vector<std::uint64_t> pair_distance_counts(const MatX3f& P, float max_distance, int cells,
                                                std::int64_t max_pairs = 0, std::uint64_t seed = 1,
                                                bool parallel = true, std::int64_t* pairs = nullptr);

}  // namespace inspire
