// Global reflective symmetry of a sampled shape (in the spirit of Podolak et al., "A
// Planar-Reflective Symmetry Transform for 3D Shapes", SIGGRAPH 2006): candidate planes through
// the centroid (principal axes and coordinate axes) refined by iterated closest-point reflection,
// scored by the share of samples whose mirror image lands on the surface; plus the tools that
// make a segmentation respect the plane.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "segmentation/sample_graph.h"

namespace inspire {

struct SymmetryOptions {
  float match_dist = 0.02f;   // a mirrored sample matches when within this distance (unit cube)
  float sdf_tolerance = 0.15f;  // ... and its SDF differs by at most this (absolute, SDF units)
  float min_score = 0.75f;    // planes scoring below this are "no symmetry"
  int refine_iterations = 8;  // ICP-style plane refinements per candidate
  int max_points = 1000;      // samples used for fitting and scoring (an even subsample)
  float converged = 1e-5f;    // refinement stops when normal and offset move less than this
};

struct SymmetryPlane {
  bool found = false;           // score >= min_score
  Vec3 normal = Vec3::UnitX();  // unit normal
  float offset = 0;             // plane: normal . x = offset
  float score = 0;              // share of samples (by count, i.e. by area) with a mirror match

  Vec3 reflect(const Vec3& x) const { return x - 2.0f * (normal.dot(x) - offset) * normal; }
  float signed_distance(const Vec3& x) const { return normal.dot(x) - offset; }
};

// Best plane over the candidates (found tells whether it passes min_score). Samples: N by 3
// positions (SDF used for matching when present). Fewer than 8 samples: not found.
SymmetryPlane detect_symmetry(const SampleSet& samples, const SymmetryOptions& options = {});

// For every sample, the sample nearest to its reflection when within max_dist, else -1.
std::vector<int> mirror_partners(const SampleSet& samples, const SymmetryPlane& plane, float max_dist);

// Makes a sample labelling mirror-consistent: samples on the negative side of the plane that
// have a mirror partner take the mirror image of their partner's segment. A segment most of
// whose samples have their partners inside it is its own mirror image (a part crossing the
// plane stays one segment, not cut by it); any other segment gets a distinct mirror copy.
// A part cut by the plane into two mirror halves joined by many graph edges across it (at least
// max(4, size / 25)) is made one segment again. Unmatched samples keep their segment.
// `plane_band` is unused (kept for callers).
// Returns the new labels (compacted 0..L-1).
std::vector<int> symmetrize_labels(const SampleSet& samples, const SampleGraph& graph, const std::vector<int>& labels,
                                   const SymmetryPlane& plane, const std::vector<int>& partners, float plane_band);

}  // namespace inspire
