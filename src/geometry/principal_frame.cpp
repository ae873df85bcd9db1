#include "geometry/principal_frame.h"

#include <Eigen/Eigenvalues>

#include "core/error.h"

namespace inspire {

PrincipalFrame principal_frame(const MatX3f& P) {
  if (P.rows() < 1) throw InputError("principal frame: no points");
  if (!P.allFinite()) throw InputError("principal frame: a point is not finite");
  PrincipalFrame f;
  const Eigen::Vector3d c = P.cast<double>().colwise().mean().transpose();
  const Eigen::MatrixXd D = P.cast<double>().rowwise() - c.transpose();
  const Eigen::Matrix3d cov = (D.transpose() * D) / static_cast<double>(P.rows());
  f.centre = c.cast<float>();
  f.mean_distance = static_cast<float>(D.rowwise().norm().mean());
  if (!(cov.trace() > 0)) return f;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);  // ascending eigenvalues
  Eigen::Matrix3d axes;
  for (int k = 0; k < 3; ++k) {
    axes.col(k) = es.eigenvectors().col(2 - k).normalized();
    f.variances(k) = static_cast<float>(std::max(0.0, es.eigenvalues()(2 - k)));
  }
  if (axes.determinant() < 0) axes.col(2) = -axes.col(2);
  f.axes = axes.cast<float>();
  return f;
}

}  // namespace inspire
