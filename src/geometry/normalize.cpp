#include "geometry/normalize.h"

namespace inspire {

Similarity unit_cube_transform(const Mesh& mesh) {
  Similarity t;
  if (mesh.V.rows() == 0) return t;
  const Vec3 lo = mesh.V.colwise().minCoeff().transpose();
  const Vec3 hi = mesh.V.colwise().maxCoeff().transpose();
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
