// Similarity transforms (rotation, uniform scale, translation) as 4x4 matrices: building,
// checking, parsing and applying them. Used by placement, the CLI's --transform and the server.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

#include "core/mesh.h"

namespace inspire {

// x' = scale * rotation * x + translation. A value type.
struct SimilarityParts {
  Eigen::Matrix3f rotation = Eigen::Matrix3f::Identity();  // proper rotation (det +1)
  float scale = 1.0f;                                       // > 0
  Vec3 translation = Vec3::Zero();
};

// The 4x4 matrix (column vectors: x' = M * [x; 1]) of scale * R * x + t.
Eigen::Matrix4f similarity_matrix(const Eigen::Matrix3f& rotation, float scale, const Vec3& translation);
Eigen::Matrix4f similarity_matrix(const SimilarityParts& parts);
// The matrix of a Similarity (core/mesh.h: no rotation).
Eigen::Matrix4f similarity_matrix(const Similarity& s);

// Splits a 4x4 matrix into rotation, uniform scale and translation. Throws InputError, naming
// `what` and the problem, when an entry is NaN or infinite, the last row is not 0 0 0 1, the
// 3x3 block is not a rotation times a positive uniform scale (relative tolerance `tolerance`),
// or its determinant is negative (a reflection) or zero.
SimilarityParts decompose_similarity(const Eigen::Matrix4f& m, const std::string& what = "transform",
                                     float tolerance = 1e-3f);

// Parses 16 numbers, row-major (the first four are the top row), separated by spaces, commas,
// semicolons or brackets, into a matrix that decompose_similarity accepts. Throws InputError
// naming `what` for a wrong count, a token that is not a number, or a non-similarity matrix.
Eigen::Matrix4f parse_transform(const std::string& text, const std::string& what = "--transform");

// Applies m to every vertex of `mesh`; a matrix with negative determinant (a reflection) also
// reverses every face's winding so outward faces stay outward.
void transform_mesh(Mesh& mesh, const Eigen::Matrix4f& m);
// The same on a copy of `mesh`.
Mesh transformed_mesh(Mesh mesh, const Eigen::Matrix4f& m);
Vec3 transform_point(const Eigen::Matrix4f& m, const Vec3& p);

// Angle in degrees of the rotation a^T b (0 when equal).
float rotation_angle_deg(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b);

// The 16 entries row-major (for JSON and the --transform flag).
std::string format_transform(const Eigen::Matrix4f& m);

}  // namespace inspire
