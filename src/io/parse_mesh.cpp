#include "io/parse_mesh.h"

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <system_error>

#include "core/error.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string lower_ext(const fs::path& p) {
  std::string e = p.extension().string();
  if (!e.empty() && e[0] == '.') e.erase(0, 1);
  return lower(e);
}

struct Flattener {
  const aiScene* scene;
  Mesh& out;
  long long max_faces;
  int dropped = 0;
  std::vector<Eigen::Vector3i> faces;
  std::vector<Vec3> verts;

  void visit(const aiNode* node, const aiMatrix4x4& parent) {
    const aiMatrix4x4 xf = parent * node->mTransformation;
    if (node->mNumMeshes > 0) {
      const int node_id = static_cast<int>(out.nodes.size());
      std::string name = node->mName.length ? node->mName.C_Str() : "node" + std::to_string(node_id);
      out.nodes.push_back(name);
      for (unsigned k = 0; k < node->mNumMeshes; ++k) {
        const aiMesh* m = scene->mMeshes[node->mMeshes[k]];
        const int base = static_cast<int>(verts.size());
        for (unsigned v = 0; v < m->mNumVertices; ++v) {
          aiVector3D p = xf * m->mVertices[v];
          verts.emplace_back(p.x, p.y, p.z);
        }
        for (unsigned f = 0; f < m->mNumFaces; ++f) {
          const aiFace& face = m->mFaces[f];
          if (face.mNumIndices != 3) {
            ++dropped;
            continue;
          }
          faces.emplace_back(base + static_cast<int>(face.mIndices[0]), base + static_cast<int>(face.mIndices[1]),
                             base + static_cast<int>(face.mIndices[2]));
          out.face_node.push_back(node_id);
          if (static_cast<long long>(faces.size()) > max_faces)
            throw InputError("more than " + std::to_string(max_faces) + " faces");
        }
      }
    }
    for (unsigned c = 0; c < node->mNumChildren; ++c) visit(node->mChildren[c], xf);
  }
};

}  // namespace

bool is_mesh_file(const fs::path& path) {
  static const char* kExt[] = {"obj", "fbx", "gltf", "glb", "ply", "stl", "off", "dae", "3ds"};
  const std::string e = lower_ext(path);
  return std::any_of(std::begin(kExt), std::end(kExt), [&](const char* k) { return e == k; });
}

LoadMeshResult parse_mesh_file(const fs::path& path, const LoadMeshOptions& options) {
  const std::string where = path.string() + ": ";
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(where + "no such file");
  if (fs::is_directory(path, ec)) throw InputError(where + "is a directory, not a mesh file");
  const auto size = fs::file_size(path, ec);
  if (ec) throw InputError(where + "cannot read (" + ec.message() + ")");
  if (size == 0) throw InputError(where + "empty file");
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(where + "cannot open for reading");
    // Assimp 5.2's PLY reader never returns on a file that starts like PLY (its magic check
    // takes "ply" in any case) but whose header has no "end_header" (an endless seek loop; seen
    // with Debian's Assimp), so such files are refused before they reach it, whatever their
    // extension. The only copy of this guard: the server relies on it too.
    std::string head(65536, '\0');
    probe.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(probe.gcount()));
    if (lower(head.substr(0, 3)) == "ply" && head.find("end_header") == std::string::npos)
      throw InputError(where + "truncated PLY header (no end_header)");
  }

  LoadMeshResult result;
  result.format = lower_ext(path);
  Assimp::Importer importer;
  // Keep lines and points out of the triangle list; they are counted as dropped.
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  // ValidateDataStructure runs before the other steps: it turns an importer's inconsistent output
  // (e.g. the OFF importer on a truncated file) into an error instead of an ai_assert abort
  // in Triangulate.
  unsigned flags = aiProcess_ValidateDataStructure | aiProcess_Triangulate | aiProcess_SortByPType;
  if (options.join_identical_vertices) flags |= aiProcess_JoinIdenticalVertices;
  const aiScene* scene = importer.ReadFile(path.string(), flags);
  if (!scene || !scene->mRootNode) {
    std::string why = importer.GetErrorString();
    if (why.empty()) why = "unrecognized or corrupt file";
    throw InputError(where + "not a readable mesh (" + why + ")");
  }
  if (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) throw InputError(where + "incomplete or truncated scene");

  Flattener flat{scene, result.mesh, options.max_faces, 0, {}, {}};
  try {
    flat.visit(scene->mRootNode, aiMatrix4x4());
  } catch (const InputError& e) {
    throw InputError(where + e.what());
  }
  result.dropped_faces = flat.dropped;
  if (flat.faces.empty()) throw InputError(where + "mesh has no triangle faces");

  Mesh& m = result.mesh;
  m.V.resize(static_cast<Eigen::Index>(flat.verts.size()), 3);
  for (size_t i = 0; i < flat.verts.size(); ++i) {
    const Vec3& p = flat.verts[i];
    if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z()))
      throw InputError(where + "vertex " + std::to_string(i) + " has a NaN or infinite coordinate");
    m.V.row(static_cast<Eigen::Index>(i)) = p;
  }
  m.F.resize(static_cast<Eigen::Index>(flat.faces.size()), 3);
  for (size_t i = 0; i < flat.faces.size(); ++i) m.F.row(static_cast<Eigen::Index>(i)) = flat.faces[i];
  return result;
}

}  // namespace inspire
