// Mirrored copies of placed parts: artists place wings and legs in pairs. When the query has a
// global reflective symmetry plane (segmentation/symmetry) and the part sits off it, the
// reflected part (winding reversed so it stays outward-facing) is offered.
#pragma once

#include <cstdint>
#include <string>

#include "core/mesh.h"
#include "segmentation/symmetry.h"

namespace inspire {

struct MirrorOptions {
  SymmetryOptions symmetry;      // plane detection on the query (in its unit cube)
  int samples = 2000;            // query samples for the detection
  std::uint64_t seed = 1;        // sampling seed
  float min_offset = 0.05f;      // the part's centroid must lie at least this share of its own
                                 // bounding-box diagonal off the plane
  float max_overlap = 0.5f;      // and the mirrored copy must not overlap the original by more
                                 // than this share of its vertices (within 1% of the diagonal)
};

// Symmetry plane of a mesh in its own (original) units: normalizes, samples and detects.
SymmetryPlane detect_mesh_symmetry(const Mesh& mesh, const MirrorOptions& options = {});

// `mesh` reflected through `plane`, faces' winding reversed (outward stays outward).
Mesh reflect_mesh(const Mesh& mesh, const SymmetryPlane& plane);

struct MirrorResult {
  bool offered = false;   // true when the mirrored copy makes sense
  Mesh mirrored;          // the copy (empty unless offered)
  SymmetryPlane plane;    // the query's plane (found = false when it has none), query units
  std::string reason;     // why no copy is offered
};

// The mirrored copy of `part` (query units) across `plane` (a plane of the query, e.g. from
// detect_mesh_symmetry), when the part is off the plane.
MirrorResult mirror_part(const Mesh& part, const SymmetryPlane& plane, const MirrorOptions& options = {});
// Convenience: detects the query's plane first.
MirrorResult mirror_part(const Mesh& part, const Mesh& query, const MirrorOptions& options = {});

}  // namespace inspire
