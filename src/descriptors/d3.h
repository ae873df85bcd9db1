// D3 global shape signature: "descriptor-descriptor-distance" histogram of sample pairs.
//
// Paper: Chaudhuri & Koltun 2010, section 2 (d3_paper_options()). Over all sample pairs i < j,
// the triple (SDF_i, SDF_j, |p_i - p_j|) is binned into a 32 x 32 x 32 histogram, symmetric in the two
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
// O(N^2) pairs; timings: bench/signature_bench.cpp, docs/experiments/descriptors.md.
//
// Channels (a deviation from the paper: measured better, see
// docs/experiments/descriptors.md#d3-channels): the signature holds several D3
// histograms side by side (HistogramPyramid::channels), each binning another per-sample value
// on its two descriptor axes, all with the same pair distances. They are compared in one
// histogram intersection per level, so the similarity is the weighted mean of the channels'
// pyramid matches. The defaults are three channels of equal weight: the paper's SDF (divided by
// the shape diameter) with pairs weighted by inverse thickness, the SDF log-normalized over the
// shape's own range (Shapira et al. 2008), and the sample's centrality (mean distance to the
// other samples). d3_paper_options() gives the paper's single channel.
//
// The retrieval figures of every setting below (channels, bins, bleeding, distances), the D2
// baseline and the variants tried and dropped: docs/experiments/descriptors.md.
#pragma once

#include <cstdint>
#include <vector>

#include "core/mesh.h"
#include "descriptors/histogram_pyramid.h"

namespace inspire {

// What a pair distance is divided by before it is binned on [0, 1] (larger values go to the
// last bin). Measured: docs/experiments/descriptors.md#d3-distance-normalization.
enum class DistanceNormalization {
  kUnitCubeDiagonal,     // sqrt(3): the largest distance in the unit cube (paper's setting:
                         // shapes are normalized to the unit cube, nothing else is said)
  kBoundingBoxDiagonal,  // diagonal of the samples' bounding box (O(N))
  kMaxPairwise,          // the shape's own largest sample-pair distance (exact, O(N^2) pass)
  kFixed,                // D3Options::fixed_max_distance / D2Options::fixed_max_distance
};

// The per-sample value a D3 channel bins on its two descriptor axes (both in [0, 1]).
enum class D3Descriptor {
  kSdf,          // samples.sdf as given: the SDF divided by the shape's diameter (paper)
  kSdfLogRange,  // Shapira et al. 2008 log normalization over this shape's robust SDF range:
                 // t = (sdf - lo) / (hi - lo) clamped to [0, 1], lo / hi the
                 // D3Options::log_range_percentile low / high percentiles of the shape's sdf,
                 // then log(alpha t + 1) / log(alpha + 1), alpha = D3Options::log_alpha.
                 // Relative thickness: fills the whole axis for every shape
  kCentrality,   // D3Options::centrality_scale * (mean distance from the sample to the other
                 // samples) / (that mean averaged over the shape), clamped to 1: scale invariant
};

struct D3Channel {
  D3Descriptor descriptor = D3Descriptor::kSdf;  // value on the two descriptor axes
  float weight = 1.0f;                // share of the signature's mass (normalized over the
                                      // channels), > 0
  float pair_weight_exponent = 0.0f;  // a pair counts (max(x_i, f) * max(x_j, f))^e, x = the
                                      // channel's value at its counting sub-bin centre, f =
                                      // D3Options::pair_weight_floor; 0 plain counts (paper);
                                      // -1 inverse thickness for kSdf: a part then weighs by
                                      // its length rather than its area. In [-4, 4]
};

// The default channels: {kSdf, 1, -1}, {kSdfLogRange, 1, 0}, {kCentrality, 1, 0}.
std::vector<D3Channel> default_d3_channels();

struct D3Options {
  int bins = 16;                      // bins per axis, power of two in [2, 128]. Paper: 32; 16
                                      // keeps the 3-channel signature as small as the paper's
                                      // (measured: see docs/experiments/descriptors.md#d3-bins)
  std::vector<D3Channel> channels = default_d3_channels();
                                      // 1 to 8 histograms in the signature (paper: one, kSdf,
                                      // plain counts); deviates from the paper: measured better,
                                      // see docs/experiments/descriptors.md#d3-channels
  float pair_weight_floor = 1.0f / 32;  // f of D3Channel::pair_weight_exponent, in (0, 1]
  float log_alpha = 4.0f;             // kSdfLogRange: Shapira's alpha (> 0)
  float log_range_percentile = 0.02f; // kSdfLogRange: lo / hi are the p and 1-p percentiles of
                                      // the shape's sdf (0: min / max as in Shapira), [0, 0.5)
  float centrality_scale = 0.5f;      // kCentrality: a sample at the shape's mean centrality sits
                                      // at this value (> 0)
  float own_bin_mass = 0.8f;          // Gaussian bleeding: share of a value's mass kept in its own
                                      // bin when centred there (paper: 0.5 -> sigma 0.7413 bins;
                                      // 0.8 -> sigma 0.39 bins, about the paper's absolute
                                      // width at half the bins; measured: see
                                      // docs/experiments/descriptors.md#d3-own_bin_mass)
  float sigma_bins = 0.0f;            // > 0 overrides own_bin_mass with an explicit sigma (bins)
  int splat_radius = 2;               // bleed into bins within this many of the own bin, [0, 4]
  DistanceNormalization distance_normalization = DistanceNormalization::kMaxPairwise;
                                      // paper: kUnitCubeDiagonal (shapes in the unit cube);
                                      // deviates: kMaxPairwise is scale invariant, measured
                                      // better (docs/experiments/descriptors.md, "D3 distance
                                      // normalization")
  float fixed_max_distance = 1.7320508f;  // divisor for DistanceNormalization::kFixed
  int sdf_subbins = 4;                // sub-bins per SDF bin of the counting grid, [1, 16]
  int distance_subbins = 4;           // sub-bins per distance bin of the counting grid, [1, 64]
  std::int64_t max_pairs = 0;         // 0: all N(N-1)/2 pairs; else keep each pair with probability
                                      // max_pairs / (N(N-1)/2): systematic sampling over j with a
                                      // seeded random start per row (deterministic). Only pays
                                      // off for N well above 3000 (pair costs measured:
                                      // docs/experiments/descriptors.md#d3-speed-and-max_pairs)
  std::uint64_t seed = 1;             // RNG seed for pair subsampling
  bool parallel = true;               // use TBB over the pair loop
};

// The paper's D3: 32 bins, own_bin_mass 0.5, one kSdf channel with plain counts, distances
// divided by the unit-cube diagonal; every other field at its default.
D3Options d3_paper_options();

struct D3Result {
  HistogramPyramid pyramid;    // kSymmetricCube, base_bins = bins, channels = options.channels
                               // in order, every level of mass 1 (channel c holds weight_c /
                               // sum of weights of it)
  float max_distance = 0;      // the divisor actually used for distances (unit-cube units)
  std::int64_t pairs = 0;      // sample pairs counted per channel (with max_pairs: the first
                               // channel's count)
};

// Computes the D3 pyramid of `samples`.
// Inputs: samples.P (N by 3, unit-cube coordinates), samples.sdf (N values in [0, 1]; values
// slightly outside are clamped; not changed). Throws InputError when N < 2, sdf is missing or
// of the wrong length, a position or SDF value is not finite, an option is out of range, or
// (all pairs) N exceeds 90,000 (use max_pairs).
D3Result compute_d3(const SampleSet& samples, const D3Options& options = {});

// The values channel `descriptor` bins for `samples` (N values in [0, 1]), as compute_d3 uses
// them. Same preconditions and errors as compute_d3.
std::vector<float> d3_descriptor_values(const SampleSet& samples, D3Descriptor descriptor,
                                        const D3Options& options = {});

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
