// Mesh loading: any format an artist has (OBJ, FBX, glTF/GLB, PLY, STL, OFF, DAE, 3DS),
// flattened to one triangle soup. Files come from anywhere, so the parser runs in a worker
// process (io/parser_sandbox.h) with a time and a memory limit: a parser that crashes, hangs or
// blows up on a hostile file costs that file a clear InputError, never the caller.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>

#include "core/mesh.h"

namespace inspire {

// Which other files a mesh file may open (an OBJ's .mtl, a glTF's .bin, textures).
enum class CompanionFiles {
  kSameFolder,  // regular files inside the file's own folder: no "..", absolute path, link out or device
  kNone,        // the file opens only itself (uploads); embedded and data-URI buffers still work
};

struct LoadMeshOptions {
  bool join_identical_vertices = true;  // weld duplicate vertices (keeps face order)
  long long max_faces = 20'000'000;     // refuse larger meshes with an InputError
  CompanionFiles companions = CompanionFiles::kSameFolder;  // what else the file may open
  bool isolate = true;                  // parse in a worker process (false: in this process)
  double time_limit_s = 60;             // isolated: a parse taking longer is ended and refused
  std::size_t memory_limit_mb = 6144;   // isolated: the worker's address-space limit
};

struct LoadMeshResult {
  Mesh mesh;                 // faces in file order for single-mesh formats (OFF, PLY, STL)
  std::string format;        // lower-case extension without the dot, e.g. "obj"
  int dropped_faces = 0;     // non-triangle primitives (points, lines) that were skipped
  // The file's up axis, as far as the file says: 0 = X, 1 = Y, 2 = Z; -1 = the format does not
  // say (OBJ, STL, PLY, OFF, 3DS). glTF/GLB is +Y by its specification; FBX carries it in its
  // global settings (Assimp's "UpAxis" / "UpAxisSign" scene metadata; Y when absent); Assimp
  // turns a Z_UP or X_UP COLLADA file into Y-up while reading it, so DAE is +Y. Coordinates are
  // never rotated by the loader: this only tells a viewer which way is up.
  int up_axis = -1;
  int up_sign = 1;           // +1 or -1: which end of up_axis is up (FBX UpAxisSign)
};

// Loads `path`, applies every node's transform, and returns one triangle list in which
// face_node[f] names the scene node that face f came from. Polygons are triangulated.
// Throws InputError naming the file and the problem for: a missing or unreadable file, an
// empty or truncated file, a file that is not a mesh, a mesh with no faces, NaN or infinite
// coordinates, more than max_faces faces, a companion file it may not open, and (isolated) a
// parser that crashed, ran out of memory or time. Thread-safe.
LoadMeshResult load_mesh(const std::filesystem::path& path, const LoadMeshOptions& options = {});

// True when the extension is one load_mesh is meant for (used to filter folders when indexing).
bool is_mesh_file(const std::filesystem::path& path);

}  // namespace inspire
