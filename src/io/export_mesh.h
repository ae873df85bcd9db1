// Mesh export through Assimp: one scene with one named node per part, for Maya, Blender,
// 3ds Max and ZBrush (GLB/glTF, OBJ, FBX; PLY and STL too).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace inspire {

struct ExportPart {
  std::string name;       // node name in the exported scene
  const Mesh* mesh;       // borrowed; its V and F are written (face_node is ignored)
  Vec3 color{0.7f, 0.7f, 0.7f};  // diffuse colour of the part's material
};

// Writes `parts` to `path`; the format follows the extension (.glb, .gltf, .obj, .fbx,
// .ply, .stl). Throws InputError for an extension no exporter handles, an empty part list,
// or a file that cannot be written (naming the path and the reason).
void export_meshes(const std::vector<ExportPart>& parts, const std::filesystem::path& path);

// The sub-mesh made of `faces` of `mesh` (vertices compacted, order of faces kept).
Mesh extract_faces(const Mesh& mesh, const std::vector<int>& faces);

}  // namespace inspire
