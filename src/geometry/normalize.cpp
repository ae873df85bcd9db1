#include "geometry/normalize.h"

#include <limits>

namespace inspire {

Similarity unit_cube_transform(const Mesh& mesh) {
  Similarity t;
  if (mesh.V.rows() == 0) return t;
  Vec3 lo, hi;
  if (mesh.F.rows() == 0) {  // no faces: every vertex counts
    lo = mesh.V.colwise().minCoeff().transpose();
    hi = mesh.V.colwise().maxCoeff().transpose();
  } else {  // only the vertices a face uses: stray vertices (or a cut part's) are not the shape
    lo = Vec3::Constant(std::numeric_limits<float>::max());
    hi = Vec3::Constant(std::numeric_limits<float>::lowest());
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
      for (int k = 0; k < 3; ++k) {
        const Vec3 p = mesh.V.row(mesh.F(f, k)).transpose();
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
  }
  const float extent = (hi - lo).maxCoeff();
  t.scale = extent > 0 ? 1.0f / extent : 1.0f;
  // Centre of the bounding box goes to the centre of the cube.
  t.translation = Vec3::Constant(0.5f) - t.scale * 0.5f * (lo + hi);
  return t;
}

void apply_transform(Mesh& mesh, const Similarity& t) {
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) mesh.V.row(i) = t.apply(mesh.V.row(i).transpose()).transpose();
}

Similarity normalize_to_unit_cube(Mesh& mesh) {
  const Similarity t = unit_cube_transform(mesh);
  apply_transform(mesh, t);
  return t;
}

}  // namespace inspire
