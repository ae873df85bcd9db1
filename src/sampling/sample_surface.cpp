#include "sampling/sample_surface.h"

#include <algorithm>
#include <random>

namespace inspire {

std::vector<float> face_areas(const Mesh& mesh) {
  std::vector<float> a(static_cast<size_t>(mesh.num_faces()));
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Vec3 p0 = mesh.V.row(mesh.F(f, 0)), p1 = mesh.V.row(mesh.F(f, 1)), p2 = mesh.V.row(mesh.F(f, 2));
    a[static_cast<size_t>(f)] = 0.5f * (p1 - p0).cross(p2 - p0).norm();
  }
  return a;
}

MatX3f face_normals(const Mesh& mesh) {
  MatX3f n(mesh.num_faces(), 3);
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Vec3 p0 = mesh.V.row(mesh.F(f, 0)), p1 = mesh.V.row(mesh.F(f, 1)), p2 = mesh.V.row(mesh.F(f, 2));
    Vec3 c = (p1 - p0).cross(p2 - p0);
    const float len = c.norm();
    n.row(f) = len > 0 ? Vec3(c / len) : Vec3::Zero();
  }
  return n;
}

SampleSet sample_surface(const Mesh& mesh, const SampleSurfaceOptions& options) {
  SampleSet s;
  const std::vector<float> area = face_areas(mesh);
  std::vector<double> cdf(area.size());
  double total = 0;
  for (size_t i = 0; i < area.size(); ++i) cdf[i] = (total += area[i]);
  if (!(total > 0) || options.count <= 0) return s;

  const MatX3f normals = face_normals(mesh);
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  s.P.resize(options.count, 3);
  s.N.resize(options.count, 3);
  s.face.resize(static_cast<size_t>(options.count));
  for (int i = 0; i < options.count; ++i) {
    const double r = u01(rng) * total;
    size_t f = static_cast<size_t>(std::upper_bound(cdf.begin(), cdf.end(), r) - cdf.begin());
    f = std::min(f, cdf.size() - 1);
    while (area[f] <= 0 && f + 1 < cdf.size()) ++f;  // never land on a zero-area face
    // Uniform point in a triangle (Osada et al. 2002): sqrt trick on barycentrics.
    const float r1 = static_cast<float>(std::sqrt(u01(rng))), r2 = static_cast<float>(u01(rng));
    const int fi = static_cast<int>(f);
    const Vec3 p0 = mesh.V.row(mesh.F(fi, 0)), p1 = mesh.V.row(mesh.F(fi, 1)), p2 = mesh.V.row(mesh.F(fi, 2));
    s.P.row(i) = (1 - r1) * p0 + r1 * (1 - r2) * p1 + r1 * r2 * p2;
    s.N.row(i) = normals.row(fi);
    s.face[static_cast<size_t>(i)] = fi;
  }
  return s;
}

SampleSet sample_subset(const SampleSet& samples, const std::vector<int>& idx) {
  SampleSet sub;
  const auto n = static_cast<Eigen::Index>(idx.size());
  sub.P.resize(n, 3);
  sub.N.resize(n, 3);
  sub.face.resize(idx.size());
  const bool sdf = samples.sdf.size() == static_cast<std::size_t>(samples.size());
  if (sdf) sub.sdf.resize(idx.size());
  for (std::size_t k = 0; k < idx.size(); ++k) {
    const auto i = static_cast<Eigen::Index>(idx[k]);
    sub.P.row(static_cast<Eigen::Index>(k)) = samples.P.row(i);
    sub.N.row(static_cast<Eigen::Index>(k)) = samples.N.row(i);
    sub.face[k] = samples.face.size() > static_cast<std::size_t>(i) ? samples.face[static_cast<std::size_t>(i)] : 0;
    if (sdf) sub.sdf[k] = samples.sdf[static_cast<std::size_t>(i)];
  }
  return sub;
}

}  // namespace inspire
