#include "assembly/similarity.h"

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <vector>

#include "core/error.h"

namespace inspire {

Eigen::Matrix4f similarity_matrix(const Eigen::Matrix3f& rotation, float scale, const Vec3& translation) {
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  m.topLeftCorner<3, 3>() = scale * rotation;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Eigen::Matrix4f similarity_matrix(const SimilarityParts& p) { return similarity_matrix(p.rotation, p.scale, p.translation); }

Eigen::Matrix4f similarity_matrix(const Similarity& s) {
  return similarity_matrix(Eigen::Matrix3f::Identity(), s.scale, s.translation);
}

SimilarityParts decompose_similarity(const Eigen::Matrix4f& m, const std::string& what, float tolerance) {
  if (!m.allFinite()) throw InputError(what + ": the matrix has NaN or infinite entries");
  if (std::abs(m(3, 0)) > tolerance || std::abs(m(3, 1)) > tolerance || std::abs(m(3, 2)) > tolerance ||
      std::abs(m(3, 3) - 1.0f) > tolerance)
    throw InputError(what + ": the last row must be 0 0 0 1 (no projective part)");
  const Eigen::Matrix3f a = m.topLeftCorner<3, 3>();
  const float det = a.determinant();
  if (!(std::abs(det) > 1e-12f)) throw InputError(what + ": the 3x3 part is singular (zero scale)");
  if (det < 0) throw InputError(what + ": the 3x3 part has a negative determinant (a reflection, not a rotation)");
  const float scale = std::cbrt(det);
  const Eigen::Matrix3f r = a / scale;
  const float err = (r.transpose() * r - Eigen::Matrix3f::Identity()).cwiseAbs().maxCoeff();
  if (err > tolerance * 10.0f)
    throw InputError(what + ": the 3x3 part is not a rotation times a uniform scale (shear or non-uniform scale)");
  // Re-orthonormalize within the tolerance.
  Eigen::JacobiSVD<Eigen::Matrix3f> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  SimilarityParts p;
  p.rotation = svd.matrixU() * svd.matrixV().transpose();
  p.scale = scale;
  p.translation = m.topRightCorner<3, 1>();
  return p;
}

Eigen::Matrix4f parse_transform(const std::string& text, const std::string& what) {
  std::string s = text;
  for (char& c : s)
    if (c == ',' || c == ';' || c == '[' || c == ']' || c == '(' || c == ')' || c == '\n' || c == '\t') c = ' ';
  std::istringstream in(s);
  std::vector<float> v;
  std::string tok;
  while (in >> tok) {
    char* end = nullptr;
    const float x = std::strtof(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0') throw InputError(what + ": '" + tok + "' is not a number");
    v.push_back(x);
  }
  if (v.size() != 16)
    throw InputError(what + ": expected 16 numbers (a 4x4 matrix, row-major), got " + std::to_string(v.size()));
  Eigen::Matrix4f m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v[static_cast<std::size_t>(4 * r + c)];
  decompose_similarity(m, what);
  return m;
}

Vec3 transform_point(const Eigen::Matrix4f& m, const Vec3& p) {
  return m.topLeftCorner<3, 3>() * p + m.topRightCorner<3, 1>();
}

void transform_mesh(Mesh& mesh, const Eigen::Matrix4f& m) {
  const Eigen::Matrix3f a = m.topLeftCorner<3, 3>();
  const Vec3 t = m.topRightCorner<3, 1>();
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    const Vec3 p = mesh.V.row(i).transpose();
    mesh.V.row(i) = (a * p + t).transpose();
  }
  if (a.determinant() < 0)
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) std::swap(mesh.F(f, 1), mesh.F(f, 2));
}

Mesh transformed_mesh(Mesh mesh, const Eigen::Matrix4f& m) {
  transform_mesh(mesh, m);
  return mesh;
}

float rotation_angle_deg(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b) {
  const Eigen::Matrix3f r = a.transpose() * b;
  const float c = std::clamp((r.trace() - 1.0f) * 0.5f, -1.0f, 1.0f);
  return std::acos(c) * 180.0f / 3.14159265358979f;
}

std::string format_transform(const Eigen::Matrix4f& m) {
  std::string out;
  char buf[32];
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      std::snprintf(buf, sizeof buf, "%.9g", static_cast<double>(m(r, c)));
      if (!out.empty()) out += ' ';
      out += buf;
    }
  return out;
}

}  // namespace inspire
