// Topology of a triangle soup for carrying segment labels to faces: vertices welded by position,
// faces adjacent across shared edges (dual graph), and connected pieces.
#pragma once

#include <vector>

#include "core/mesh.h"

namespace inspire {

struct FaceGraphOptions {
  // Vertices closer than this fraction of the bounding-box diagonal are welded (0: exact
  // positions only). Soups often repeat vertices per face.
  float weld_tolerance = 1e-6f;
};

// An edge of the dual graph: faces f < g share a mesh edge.
struct FaceEdge {
  int f = 0;
  int g = 0;
  float length = 0;     // length of the shared mesh edge
  float cos_angle = 1;  // cosine between the two (consistently oriented) face normals: 1 flat,
                        // -1 a knife edge
  bool concave = false; // the fold is concave seen from outside (see FaceGraph::orientation)
};

// Faces, their adjacency and pieces. A value type; safe for concurrent reads.
struct FaceGraph {
  int num_faces = 0;
  std::vector<int> vertex_id;     // V: welded id of each mesh vertex
  std::vector<FaceEdge> edges;    // dual edges, each listed once
  std::vector<int> offset, adj, adj_edge;  // CSR adjacency over `edges`
  std::vector<int> piece;         // F: connected piece (faces sharing welded vertices)
  int num_pieces = 0;
  std::vector<float> area;        // F face areas
  MatX3f centroid;                // F by 3 face centroids
  MatX3f normal;                  // F by 3 unit normals as stored (zero for degenerate faces)
  // F: +1 or -1 so that orientation[f] * normal[f] points out of the solid: faces are made
  // consistent across manifold edges within each piece, and each piece is turned so that its
  // signed volume is positive (closed pieces: exact; open ones: a best guess).
  std::vector<signed char> orientation;
  bool degenerate_free = true;    // no zero-area faces
};

// Builds the dual graph. Degenerate faces (repeated vertex, zero area) are kept as nodes; faces
// with an out-of-range vertex index make it throw InputError. Non-manifold edges (more than two
// faces) join every pair of their faces. Duplicated faces are adjacent to each other.
FaceGraph build_face_graph(const Mesh& mesh, const FaceGraphOptions& options = {});

// Connected components of faces whose labels agree, over the dual graph; one id per face and
// the count in *count.
std::vector<int> face_label_components(const FaceGraph& graph, const std::vector<int>& labels, int* count = nullptr);

}  // namespace inspire
