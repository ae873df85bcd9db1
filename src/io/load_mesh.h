// Mesh loading through Assimp: any format an artist has (OBJ, FBX, glTF/GLB, PLY, STL, OFF,
// DAE, 3DS), flattened to one triangle soup.
#pragma once

#include <filesystem>
#include <string>

#include "core/mesh.h"

namespace inspire {

struct LoadMeshOptions {
  bool join_identical_vertices = true;  // weld duplicate vertices (keeps face order)
  long long max_faces = 20'000'000;     // refuse larger meshes with an InputError
};

struct LoadMeshResult {
  Mesh mesh;                 // faces in file order for single-mesh formats (OFF, PLY, STL)
  std::string format;        // lower-case extension without the dot, e.g. "obj"
  int dropped_faces = 0;     // non-triangle primitives (points, lines) that were skipped
};

// Loads `path`, applies every node's transform, and returns one triangle list in which
// face_node[f] names the scene node that face f came from. Polygons are triangulated.
// Throws InputError naming the file and the problem for: a missing or unreadable file, an
// empty or truncated file, a file that is not a mesh, a mesh with no faces, NaN or infinite
// coordinates, or more than max_faces faces.
LoadMeshResult load_mesh(const std::filesystem::path& path, const LoadMeshOptions& options = {});

// True when the extension is one load_mesh is meant for (used to filter folders when indexing).
bool is_mesh_file(const std::filesystem::path& path);

}  // namespace inspire
