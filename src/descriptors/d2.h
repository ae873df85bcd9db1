// D2 shape distribution: the baseline global signature (Osada, Funkhouser, Chazelle & Dobkin,
// "Shape Distributions", ACM TOG 2002): a histogram of the distances between pairs of surface
// points, here all pairs (or a seeded random subset) of the shape's surface samples.
//
// Binned like one axis of D3 (Gaussian bleeding with the same half-mass-in-own-bin rule,
// distances divided by the same choice of scale), normalized to mass 1, and extended to a
// kLine pyramid (64, 32, ..., 1) so it is compared exactly like D3: histogram intersection per
// level with exponential attenuation (pyramid_similarity / signature_similarity /
// SignatureIndex in histogram_pyramid.h).
#pragma once

#include <cstdint>

#include "core/mesh.h"
#include "descriptors/d3.h"
#include "descriptors/histogram_pyramid.h"

namespace inspire {

struct D2Options {
  int bins = 64;                      // distance bins, power of two in [2, 4096]
  float own_bin_mass = 0.5f;          // Gaussian bleeding as in D3 (0.5 -> sigma 0.7413 bins)
  float sigma_bins = 0.0f;            // > 0 overrides own_bin_mass with an explicit sigma (bins)
  int splat_radius = 2;               // bleed into bins within this many of the own bin, [0, 8]
  DistanceNormalization distance_normalization = DistanceNormalization::kUnitCubeDiagonal;
  float fixed_max_distance = 1.7320508f;  // divisor for DistanceNormalization::kFixed
  int distance_subbins = 16;          // sub-bins per bin of the counting grid, [1, 256]
  std::int64_t max_pairs = 0;         // 0: all pairs; else keep each with probability
                                      // max_pairs / (N(N-1)/2) (seeded, deterministic; as in D3)
  std::uint64_t seed = 1;             // RNG seed for pair subsampling
  bool parallel = true;               // use TBB over the pair loop
};

struct D2Result {
  HistogramPyramid pyramid;    // kLine, base_bins = bins, every level of mass 1
  float max_distance = 0;      // the divisor actually used for distances (unit-cube units)
  std::int64_t pairs = 0;      // number of sample pairs counted
};

// Computes the D2 pyramid of samples.P (N by 3, unit-cube coordinates; sdf is not used).
// Throws InputError when N < 2, a position is not finite, an option is out of range, or (all
// pairs) N exceeds 90,000 (use max_pairs).
D2Result compute_d2(const SampleSet& samples, const D2Options& options = {});

// One-shot convenience: compute_d2 then Signature::quantize.
Signature d2_signature(const SampleSet& samples, const D2Options& options = {},
                       const QuantizeOptions& quantize = {});

}  // namespace inspire
