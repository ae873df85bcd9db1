// 4-Points Congruent Sets (Aiger, Mitra and Cohen-Or, "4-Points Congruent Sets for Robust
// Pairwise Surface Registration", SIGGRAPH 2008), with uniform scale: coarse global alignment
// of two sampled shapes without an initial guess, as the paper's placement uses (section 4.2).
//
// A base of 4 roughly coplanar, widely spread points is drawn from the target; its two
// affine-invariant ratios (and the ratio of its two segment lengths, invariant under scale)
// select every congruent 4-point set in the source through a k-d tree over the intermediate
// points of all source pairs; each set gives a similarity (closed form, Umeyama 1991) that is
// scored by the largest common pointset (share of target samples with a source sample within
// delta). Seeded; deterministic for a given seed.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/mesh.h"

namespace inspire {

struct FourPcsOptions {
  int iterations = 1000;        // maximum number of bases drawn (paper: 1000 iterations)
  int patience = 6;             // ... but stop after this many bases in a row that did not improve
                                // the best LCP by 0.01 (deterministic, unlike a time limit; on the
                                // LPSB placement test the paper's 1000 never run out)
  int max_seconds_ms = 0;       // optional wall-clock cap (0: none; makes results load-dependent)
  float delta = 0.02f;          // LCP inlier distance, target units (unit cube of the target)
  float overlap = 0.8f;         // expected share of the target that overlaps the source; sets
                                // the base width (wider bases are more accurate)
  int source_points = 200;      // source samples whose pairs are searched for congruent sets
  int target_points = 200;      // target samples bases are drawn from
  int score_points = 400;       // target samples used for the LCP score
  bool allow_scale = true;      // estimate a uniform scale (else rigid)
  float min_scale = 0.6f;       // accepted range of the source-to-target scale (both shapes in
  float max_scale = 1.7f;       // their unit cubes, so corresponding shapes are near 1)
  float normal_tolerance_deg = 45.0f;  // congruent points must have matching normals (up to sign)
  float accept_lcp = 0.9f;      // stop early once an alignment reaches this LCP (after min_bases)
  int min_bases = 4;            // bases always tried before an early stop
  int max_candidates = 8;       // distinct alignments kept, best first
  std::uint64_t seed = 1;       // RNG seed
};

// One alignment hypothesis: target ~ transform * source.
struct AlignmentCandidate {
  Eigen::Matrix4f transform = Eigen::Matrix4f::Identity();  // source coordinates -> target
  float lcp = 0;               // share of (score) target points with a source point within delta
};

struct FourPcsResult {
  std::vector<AlignmentCandidate> candidates;  // distinct (different rotation or place), best first
  int bases = 0;               // bases drawn
  long long congruent_sets = 0;  // congruent sets scored
};

// Aligns `source` to `target` (N by 3 points with unit normals, any orientation; normals may be
// flipped). Both in comparable units (e.g. each in its unit cube). Returns no candidates when
// either has fewer than 4 points or no base could be drawn (all points collinear).
FourPcsResult four_pcs(const MatX3f& source, const MatX3f& source_normals, const MatX3f& target,
                       const MatX3f& target_normals, const FourPcsOptions& options = {});

// Umeyama's closed-form least-squares similarity (or rigid motion with allow_scale = false)
// mapping src[i] to dst[i], optionally weighted; identity for fewer than 3 points.
Eigen::Matrix4f fit_similarity(const MatX3f& src, const MatX3f& dst, bool allow_scale,
                               const std::vector<float>* weights = nullptr);

}  // namespace inspire
