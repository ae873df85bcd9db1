// Core geometry types shared by every stage of the pipeline.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace inspire {

using Vec3 = Eigen::Vector3f;
// N by 3 row-major float matrix (positions or normals); row-major so rows are contiguous
// xyz triples that Embree and nanoflann can read in place.
using MatX3f = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
// F by 3 row-major vertex indices of triangles.
using MatX3i = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

// A triangle soup flattened from a scene graph. Owns its arrays; a value type, not
// thread-safe for concurrent mutation, safe for concurrent reads.
struct Mesh {
  MatX3f V;                         // vertices, V by 3
  MatX3i F;                         // triangles, F by 3, 0-based indices into V
  std::vector<int> face_node;       // F entries: index into `nodes` of each face's source node
  std::vector<std::string> nodes;   // names of the scene-graph nodes that contributed faces

  int num_vertices() const { return static_cast<int>(V.rows()); }
  int num_faces() const { return static_cast<int>(F.rows()); }
};

// Similarity transform x' = scale * x + translation, the mapping from the model's original
// coordinates to the unit cube (see geometry/normalize.h).
struct Similarity {
  float scale = 1.0f;
  Vec3 translation = Vec3::Zero();
  Vec3 apply(const Vec3& x) const { return scale * x + translation; }
  Vec3 inverse(const Vec3& y) const { return (y - translation) / scale; }
};

// Surface samples of a shape, with per-sample normal, source face and (once computed) the
// shape diameter. All arrays have the same length N.
struct SampleSet {
  MatX3f P;                // N by 3 positions, unit-cube coordinates
  MatX3f N;                // N by 3 unit face normals (orientation as stored in the mesh)
  std::vector<int> face;   // N source face indices
  std::vector<float> sdf;  // N shape diameters normalized by the shape diameter, in [0, 1];
                           // empty until descriptors/shape_diameter has run
  int size() const { return static_cast<int>(P.rows()); }
};

}  // namespace inspire
