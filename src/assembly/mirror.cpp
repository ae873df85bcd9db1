#include "assembly/mirror.h"

#include <algorithm>
#include <cstdio>

#include "core/error.h"
#include "geometry/knn.h"
#include "geometry/normalize.h"
#include "sampling/sample_surface.h"

namespace inspire {

SymmetryPlane detect_mesh_symmetry(const Mesh& mesh, const MirrorOptions& o) {
  if (mesh.num_faces() == 0) throw InputError("mirror: the mesh has no faces");
  if (!mesh.V.allFinite()) throw InputError("mirror: the mesh has NaN or infinite coordinates");
  Mesh unit = mesh;
  const Similarity t = normalize_to_unit_cube(unit);
  SampleSurfaceOptions so;
  so.count = o.samples;
  so.seed = o.seed;
  const SampleSet s = sample_surface(unit, so);
  SymmetryPlane p = detect_symmetry(s, o.symmetry);
  // Back to the mesh's units: n . (scale x + t) = offset  =>  n . x = (offset - n . t) / scale.
  p.offset = (p.offset - p.normal.dot(t.translation)) / t.scale;
  return p;
}

Mesh reflect_mesh(const Mesh& mesh, const SymmetryPlane& plane) {
  Mesh out = mesh;
  const Vec3 n = plane.normal.normalized();
  SymmetryPlane p = plane;
  p.normal = n;
  for (Eigen::Index i = 0; i < out.V.rows(); ++i) out.V.row(i) = p.reflect(out.V.row(i).transpose()).transpose();
  for (Eigen::Index f = 0; f < out.F.rows(); ++f) std::swap(out.F(f, 1), out.F(f, 2));
  return out;
}

MirrorResult mirror_part(const Mesh& part, const SymmetryPlane& plane, const MirrorOptions& o) {
  if (part.num_faces() == 0) throw InputError("mirror: the part has no faces");
  if (!part.V.allFinite()) throw InputError("mirror: the part has NaN or infinite coordinates");
  MirrorResult r;
  r.plane = plane;
  if (!plane.found) {
    r.reason = "the query has no reflective symmetry plane";
    return r;
  }
  if (!(plane.normal.norm() > 0.5f)) throw InputError("mirror: the plane normal is not a unit vector");
  const Vec3 lo = part.V.colwise().minCoeff(), hi = part.V.colwise().maxCoeff();
  const float diag = (hi - lo).norm();
  const Vec3 c = part.V.colwise().mean().transpose();
  SymmetryPlane p = plane;
  p.normal.normalize();
  const float off = std::abs(p.signed_distance(c));
  if (off < o.min_offset * diag) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "the part sits on the symmetry plane (centroid %.3g from it, part diagonal %.3g)", off, diag);
    r.reason = buf;
    return r;
  }
  Mesh m = reflect_mesh(part, p);
  // A part that is already its own mirror image (it straddles the plane) needs no copy.
  const KnnIndex idx(part.V);
  int overlap = 0;
  const float tol2 = (0.01f * diag) * (0.01f * diag);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    const KnnHit h = idx.nearest(m.V.row(i).data());
    if (h.index >= 0 && h.dist2 <= tol2) ++overlap;
  }
  if (overlap > o.max_overlap * static_cast<float>(m.V.rows())) {
    r.reason = "the mirrored copy would overlap the part itself";
    return r;
  }
  r.offered = true;
  r.mirrored = std::move(m);
  return r;
}

MirrorResult mirror_part(const Mesh& part, const Mesh& query, const MirrorOptions& options) {
  return mirror_part(part, detect_mesh_symmetry(query, options), options);
}

}  // namespace inspire
