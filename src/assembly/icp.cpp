#include "assembly/icp.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "assembly/four_pcs.h"
#include "assembly/similarity.h"

namespace inspire {

namespace {

// One linearized point-to-plane step with scale: minimizes sum ((x_i + w x (x_i - c) + sigma (x_i - c)
// + t - q_i) . n_i)^2 over rotation w, log-scale sigma and translation t, where x_i are the
// transformed source points; returns the update as a 4x4 similarity.
Eigen::Matrix4f plane_step(const MatX3f& x, const MatX3f& q, const MatX3f& n, bool allow_scale) {
  const Eigen::Index k = x.rows();
  const Vec3 c = x.colwise().mean().transpose();
  Eigen::Matrix<double, 7, 7> A = Eigen::Matrix<double, 7, 7>::Zero();
  Eigen::Matrix<double, 7, 1> b = Eigen::Matrix<double, 7, 1>::Zero();
  for (Eigen::Index i = 0; i < k; ++i) {
    const Vec3 p = x.row(i).transpose() - c, ni = n.row(i).transpose();
    Eigen::Matrix<double, 7, 1> J;
    J.head<3>() = p.cross(ni).cast<double>();
    J.segment<3>(3) = ni.cast<double>();
    J(6) = allow_scale ? static_cast<double>(p.dot(ni)) : 0.0;
    const double r = static_cast<double>((x.row(i) - q.row(i)).dot(n.row(i)));
    A += J * J.transpose();
    b -= J * r;
  }
  A.diagonal().array() += 1e-9 * (A.trace() + 1e-12);
  if (!allow_scale) A(6, 6) += 1.0;
  const Eigen::Matrix<double, 7, 1> u = A.ldlt().solve(b);
  if (!u.allFinite()) return Eigen::Matrix4f::Identity();
  const Eigen::Vector3d w = u.head<3>();
  const double ang = w.norm();
  Eigen::Matrix3f R = Eigen::Matrix3f::Identity();
  if (ang > 1e-12) R = Eigen::AngleAxisf(static_cast<float>(ang), (w / ang).cast<float>()).toRotationMatrix();
  const float s = static_cast<float>(std::exp(u(6)));
  // x' = s R (x - c) + c + t
  const Vec3 t = u.segment<3>(3).cast<float>();
  return similarity_matrix(R, s, c + t - s * R * c);
}

}  // namespace

IcpResult icp(const MatX3f& source, const KnnIndex& sindex, const MatX3f& target, const Eigen::Matrix4f& initial,
              const IcpOptions& o, const MatX3f* target_normals) {
  IcpResult res;
  res.transform = initial;
  const Eigen::Index n = target.rows();
  if (n < 3 || sindex.size() < 3) return res;
  std::vector<int> match(static_cast<std::size_t>(n));
  std::vector<float> dist(static_cast<std::size_t>(n));
  std::vector<float> sorted;
  MatX3f src, dst, nrm;
  const bool planes = target_normals && target_normals->rows() == target.rows();
  auto correspond = [&](const Eigen::Matrix4f& M) {
    const Eigen::Matrix4f inv = M.inverse();
    const float s = std::cbrt(M.topLeftCorner<3, 3>().determinant());
    for (Eigen::Index i = 0; i < n; ++i) {
      const Vec3 q = transform_point(inv, target.row(i).transpose());
      const KnnHit h = sindex.nearest(q.data());
      match[static_cast<std::size_t>(i)] = h.index;
      dist[static_cast<std::size_t>(i)] = h.index >= 0 ? std::sqrt(h.dist2) * s : 1e30f;
    }
  };
  for (int it = 0; it < o.max_iterations; ++it) {
    correspond(res.transform);
    sorted.assign(dist.begin(), dist.end());
    const std::size_t keep = std::max<std::size_t>(3, static_cast<std::size_t>(o.trim * static_cast<float>(n)));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(std::min(keep, sorted.size()) - 1),
                     sorted.end());
    const float cut = std::min(sorted[std::min(keep, sorted.size()) - 1], o.max_distance);
    src.resize(n, 3);
    dst.resize(n, 3);
    if (planes) nrm.resize(n, 3);
    Eigen::Index k = 0;
    double ss = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (dist[static_cast<std::size_t>(i)] > cut || match[static_cast<std::size_t>(i)] < 0) continue;
      src.row(k) = source.row(match[static_cast<std::size_t>(i)]);
      dst.row(k) = target.row(i);
      if (planes) nrm.row(k) = target_normals->row(i);
      ss += static_cast<double>(dist[static_cast<std::size_t>(i)]) * dist[static_cast<std::size_t>(i)];
      ++k;
    }
    res.iterations = it + 1;
    if (k < 3) break;
    res.rms = static_cast<float>(std::sqrt(ss / static_cast<double>(k)));
    src.conservativeResize(k, 3);
    dst.conservativeResize(k, 3);
    Eigen::Matrix4f next;
    if (planes) {
      nrm.conservativeResize(k, 3);
      MatX3f x(k, 3);
      for (Eigen::Index i = 0; i < k; ++i) x.row(i) = transform_point(res.transform, src.row(i).transpose()).transpose();
      next = plane_step(x, dst, nrm, o.allow_scale) * res.transform;
    } else {
      next = fit_similarity(src, dst, o.allow_scale);
    }
    const float change = (next - res.transform).cwiseAbs().maxCoeff();
    res.transform = next;
    if (change < o.tolerance) {
      res.converged = true;
      break;
    }
  }
  correspond(res.transform);
  int in = 0;
  for (float d : dist) in += d <= o.inlier_distance;
  res.inlier_fraction = static_cast<float>(in) / static_cast<float>(n);
  return res;
}

IcpResult icp(const MatX3f& source, const MatX3f& target, const Eigen::Matrix4f& initial, const IcpOptions& options,
              const MatX3f* target_normals) {
  const KnnIndex index(source);
  return icp(source, index, target, initial, options, target_normals);
}

}  // namespace inspire
