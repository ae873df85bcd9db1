// What our own mesh readers (PLY, OFF) share: polygons as a file lists them become triangles in
// file order, each a fan around its first corner, with every index checked; then the file's
// vertices are kept as they are or welded.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace inspire {

// Options of our readers (parse_ply, parse_off).
struct SoupReadOptions {
  bool weld = true;                  // as build_triangle_mesh below
  long long max_faces = 20'000'000;  // more triangles than this is an error
};

struct TriangleMesh {
  MatX3f V;               // vertices (see build_triangle_mesh)
  MatX3i F;               // triangles in file order; a polygon becomes a fan around its first corner
  int dropped_faces = 0;  // faces with fewer than three corners (points, lines), skipped
};

// Collects the faces of one file, corner by corner. Throws InputError, its message starting
// with `format` (e.g. "PLY"), for an index outside [0, num_vertices) and for more than
// max_faces triangles. Not thread-safe; one per file.
class FanTriangulator {
 public:
  FanTriangulator(std::string format, std::int64_t num_vertices, long long max_faces);

  void reserve(std::size_t triangles) { tris_.reserve(3 * triangles); }
  void begin_face() { corners_ = 0; }
  void corner(std::int64_t vertex);
  void end_face();

  std::uint64_t faces() const { return face_; }  // faces ended so far
  int dropped() const { return dropped_; }
  const std::vector<int>& triangles() const { return tris_; }  // three vertex indices each

 private:
  std::string format_;
  std::int64_t num_vertices_;
  long long max_faces_;
  std::vector<int> tris_;
  int dropped_ = 0;
  std::uint64_t face_ = 0;
  std::int64_t corners_ = 0;
  int first_ = 0;
  int prev_ = 0;
};

// The mesh of the file's vertices `xyz` (three floats each) and the triangles collected. With
// `weld`, vertices no triangle uses are dropped and vertices with equal coordinates become the
// first of them, the rest keeping their file order (as Assimp's JoinIdenticalVertices did,
// though it also joins positions a few float steps apart); without, the file's vertices stay as
// they are.
TriangleMesh build_triangle_mesh(const std::vector<float>& xyz, const FanTriangulator& faces, bool weld);

}  // namespace inspire
