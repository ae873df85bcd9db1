// 3-D convex hulls of point subsets, for the convexity tests of the segmentation merge step: a
// quickhull in double precision (Barber, Dobkin and Huhdanpaa 1996), with Qhull as the fallback
// for inputs it does not trust (near-degenerate sets). Faster than Qhull on the merge's 10-500
// point sets (docs/experiments/segmentation.md#quickhull-against-qhull); results agree with
// Qhull to ~1e-5 of the set's extent (~1e-4 on thin slabs).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "core/mesh.h"

namespace inspire {

struct ConvexHull {
  bool valid = false;            // false when the points span less than 3 dimensions (or Qhull failed)
  double volume = 0;             // enclosed volume (0 when not valid)
  double area = 0;               // surface area of the hull (0 when not valid)
  std::vector<int> vertices;     // indices (into the caller's point list) of the hull's vertices
  // Facet planes (nx, ny, nz, d) with outward unit normal: n.x + d <= 0 inside the hull.
  std::vector<Eigen::Vector4d> planes;
  bool from_qhull = false;        // made by the Qhull fallback (the quickhull refused the input)

  // Distance from x to the hull's boundary when x is inside (>= 0), negative outside.
  double depth(const Vec3& x) const;
  // depth(x) when the surface normal n at x faces the nearest hull facet (n . facet normal > 0),
  // else 0: the inner side of a thin shell (cup, vase, table top) faces away from the hull and
  // is not a dent, while a crease between two parts faces the facet bridging it.
  double facing_depth(const Vec3& x, const Vec3& n) const;
  // The mean over the rows `pts` of `P` (N by 3) of facing_depth(P_i, N_i), or of
  // max(0, depth(P_i)) when `normals` is null: how deep a point set lies inside the hull (the
  // merge's concavity). Equal to the per-point calls up to rounding (hull vertices, at depth 0,
  // are skipped; the facets are scanned four at a time, AVX2 where the CPU has it). 0 when not
  // valid or pts is empty.
  double mean_depth(const MatX3f& P, const MatX3f* normals, const std::vector<int>& pts) const;
};

// Hull of the rows `subset` of `points` (N by 3). Indices in the result refer to rows of
// `points`. Fewer than 4 points, or (near-)coplanar points, give valid = false with the
// vertex list set to the subset itself. Thread-safe (reentrant Qhull, no shared state).
ConvexHull convex_hull(const MatX3f& points, const std::vector<int>& subset);

// The same hull from Qhull alone (the fallback of convex_hull; the reference its tests compare
// against). A fixed set-up cost per call (see
// docs/experiments/segmentation.md#quickhull-against-qhull).
ConvexHull convex_hull_qhull(const MatX3f& points, const std::vector<int>& subset);

}  // namespace inspire
