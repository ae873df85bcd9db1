#include "io/parse_mesh.h"

#include <assimp/BaseImporter.h>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <string_view>
#include <system_error>
#include <vector>

#include "core/error.h"
#include "core/printable.h"
#include "io/companion_io.h"
#include "io/collada_checks.h"
#include "io/header_checks.h"
#include "io/off_reader.h"
#include "io/ply_reader.h"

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

  // A node's transform to the scene root (the product of its own and its ancestors').
  static aiMatrix4x4 global_transform(const aiNode* node) {
    aiMatrix4x4 g;
    for (const aiNode* n = node; n; n = n->mParent) g = n->mTransformation * g;
    return g;
  }

  // A skinned mesh's vertices as the scene shows them: each vertex blended over its bones,
  // sum of weight * (bone node's global transform * bone offset (inverse bind matrix)) * v,
  // weights normalized. glTF ignores a skinned mesh node's own transform (so do we); a rigid
  // mesh parented to a bone node (a pistol in a hand) follows that node's global transform
  // in visit(), so both agree only when the skin is applied. Empty for a mesh without bones,
  // or when a bone names no node (then the mesh is placed by its node's transform as before).
  // A vertex no bone weighs keeps its mesh node's transform `node_xf`.
  std::vector<aiVector3D> skin(const aiMesh* m, const aiMatrix4x4& node_xf) const {
    if (!m->HasBones()) return {};
    std::vector<aiVector3D> sum(m->mNumVertices, aiVector3D(0, 0, 0));
    std::vector<float> weight(m->mNumVertices, 0.0f);
    for (unsigned b = 0; b < m->mNumBones; ++b) {
      const aiBone* bone = m->mBones[b];
      const aiNode* joint = scene->mRootNode->FindNode(bone->mName);
      if (!joint) return {};
      const aiMatrix4x4 bm = global_transform(joint) * bone->mOffsetMatrix;
      for (unsigned w = 0; w < bone->mNumWeights; ++w) {
        const aiVertexWeight& vw = bone->mWeights[w];
        if (vw.mVertexId >= m->mNumVertices || !(vw.mWeight > 0)) continue;
        sum[vw.mVertexId] += (bm * m->mVertices[vw.mVertexId]) * vw.mWeight;
        weight[vw.mVertexId] += vw.mWeight;
      }
    }
    for (unsigned v = 0; v < m->mNumVertices; ++v)
      sum[v] = weight[v] > 0 ? sum[v] / weight[v] : node_xf * m->mVertices[v];
    return sum;
  }

  void visit(const aiNode* node, const aiMatrix4x4& parent) {
    const aiMatrix4x4 xf = parent * node->mTransformation;
    if (node->mNumMeshes > 0) {
      const int node_id = static_cast<int>(out.nodes.size());
      std::string name = node->mName.length ? node->mName.C_Str() : "node" + std::to_string(node_id);
      out.nodes.push_back(name);
      for (unsigned k = 0; k < node->mNumMeshes; ++k) {
        const aiMesh* m = scene->mMeshes[node->mMeshes[k]];
        const int base = static_cast<int>(verts.size());
        const std::vector<aiVector3D> skinned = skin(m, xf);
        for (unsigned v = 0; v < m->mNumVertices; ++v) {
          const aiVector3D p = skinned.empty() ? xf * m->mVertices[v] : skinned[v];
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

namespace {

constexpr std::size_t kHeadBytes = 65536;

// PLY and OFF go to our readers by extension or by content, whatever the extension: Assimp's
// PLY reader misreads binary data after end_header and crashes on malformed files, its OFF
// reader clamps out-of-range indices and silently drops faces of more than nine corners.
bool is_ply(const std::string& ext, std::string_view head) {
  return ext == "ply" || lower(std::string(head.substr(0, 3))) == "ply";
}

bool is_off(const std::string& ext, std::string_view head) { return ext == "off" || starts_like_off(head); }

std::string read_whole(const fs::path& path, std::uint64_t size) {
  std::string bytes(static_cast<std::size_t>(size), '\0');
  std::ifstream in(path, std::ios::binary);
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!in || in.gcount() != static_cast<std::streamsize>(bytes.size())) throw InputError("cannot read the whole file");
  return bytes;
}

// One node for the whole file, named as the Assimp path named it.
LoadMeshResult single_node(TriangleMesh g, const std::string& ext, const std::string& node) {
  LoadMeshResult r;
  r.format = ext;
  r.dropped_faces = g.dropped_faces;
  r.mesh.V = std::move(g.V);
  r.mesh.F = std::move(g.F);
  r.mesh.nodes = {node};
  r.mesh.face_node.assign(static_cast<std::size_t>(r.mesh.F.rows()), 0);
  return r;
}

// LoadMeshResult::up_axis from the format and the scene's metadata.
void up_axis_of(const aiScene* scene, const std::string& ext, LoadMeshResult& r) {
  if (ext == "gltf" || ext == "glb" || ext == "dae") r.up_axis = 1;
  if (ext == "fbx") r.up_axis = 1;  // FBX's default when its global settings do not say
  if (!scene->mMetaData || ext == "gltf" || ext == "glb" || ext == "dae") return;
  std::int32_t axis = -1, sign = 1;
  if (!scene->mMetaData->Get("UpAxis", axis) || axis < 0 || axis > 2) return;
  r.up_axis = axis;
  if (scene->mMetaData->Get("UpAxisSign", sign)) r.up_sign = sign < 0 ? -1 : 1;
}

LoadMeshResult parse_with_assimp(const fs::path& path, const std::string& ext, const LoadMeshOptions& options) {
  LoadMeshResult result;
  result.format = ext;
  Assimp::Importer importer;
  // Assimp's own PLY and OFF readers never run, not even on a file whose extension no reader
  // claims and whose content they would take.
  for (const char* ext_of_ours : {"ply", "off"}) {
    if (Assimp::BaseImporter* ours = importer.GetImporter(ext_of_ours)) {
      importer.UnregisterLoader(ours);
      delete ours;  // unregistered, the importer no longer owns it
    }
  }
  auto* io = new CompanionIOSystem(path, options.companions);
  importer.SetIOHandler(io);  // the importer owns it; `io` stays valid while `importer` lives
  // When the file asked for something it may not open, the first such refusal is the message
  // (Assimp's own words follow in parentheses): a failed import is then most likely its result.
  const auto failure = [&](const std::string& what, const std::string& detail) {
    if (io->refusals().empty()) return InputError(detail.empty() ? what : what + " (" + detail + ")");
    return InputError(io->refusals().front() + " (" + (detail.empty() ? what : detail) + ")");
  };
  // Keep lines and points out of the triangle list; they are counted as dropped.
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  // ValidateDataStructure runs before the other steps: it turns an importer's inconsistent output
  // (e.g. an out-of-range index) into an error instead of an ai_assert abort in Triangulate.
  unsigned flags = aiProcess_ValidateDataStructure | aiProcess_Triangulate | aiProcess_SortByPType;
  if (options.join_identical_vertices) flags |= aiProcess_JoinIdenticalVertices;
  const aiScene* scene = importer.ReadFile(path.string(), flags);
  if (!scene || !scene->mRootNode) {
    std::string why = printable(importer.GetErrorString(), 300);  // importers quote the file
    if (why.empty()) why = "unrecognized or corrupt file";
    throw failure("not a readable mesh", why);
  }
  if (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) throw failure("incomplete or truncated scene", "");

  up_axis_of(scene, ext, result);
  Flattener flat{scene, result.mesh, options.max_faces, 0, {}, {}};
  flat.visit(scene->mRootNode, aiMatrix4x4());
  result.dropped_faces = flat.dropped;
  if (flat.faces.empty()) throw failure("mesh has no triangle faces", "");

  Mesh& m = result.mesh;
  m.V.resize(static_cast<Eigen::Index>(flat.verts.size()), 3);
  for (size_t i = 0; i < flat.verts.size(); ++i) m.V.row(static_cast<Eigen::Index>(i)) = flat.verts[i];
  m.F.resize(static_cast<Eigen::Index>(flat.faces.size()), 3);
  for (size_t i = 0; i < flat.faces.size(); ++i) m.F.row(static_cast<Eigen::Index>(i)) = flat.faces[i];
  return result;
}

}  // namespace

LoadMeshResult parse_mesh_file(const fs::path& path, const LoadMeshOptions& options) {
  const std::string where = path.string() + ": ";
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) throw InputError(where + "no such file");
  if (fs::is_directory(st)) throw InputError(where + "is a directory, not a mesh file");
  if (!fs::is_regular_file(st)) throw InputError(where + "is not a regular file (a device, fifo or socket)");
  const auto size = fs::file_size(path, ec);
  if (ec) throw InputError(where + "cannot read (" + ec.message() + ")");
  if (size == 0) throw InputError(where + "empty file");

  std::string head(static_cast<std::size_t>(std::min<std::uintmax_t>(size, kHeadBytes)), '\0');
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(where + "cannot open for reading");
    probe.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(probe.gcount()));
  }
  const std::string ext = lower_ext(path);
  LoadMeshResult result;
  try {
    if (is_ply(ext, head)) {
      // Assimp's PLY root node has no name; the flattening named it node0.
      result = single_node(parse_ply(read_whole(path, size), SoupReadOptions{options.join_identical_vertices, options.max_faces}),
                           ext, "node0");
    } else if (is_off(ext, head)) {
      result = single_node(parse_off(read_whole(path, size), SoupReadOptions{options.join_identical_vertices, options.max_faces}),
                           ext, "<OFFRoot>");
    } else if (!is_mesh_file(path)) {
      // Assimp reads dozens more formats; only those Inspire is meant for reach it.
      throw InputError("not a mesh format Inspire reads ('." + ext +
                       "'; it reads OBJ, FBX, glTF/GLB, PLY, STL, OFF, DAE and 3DS)");
    } else {
      check_mesh_header(ext, head, size);
      if (ext == "dae") check_collada(read_whole(path, size));
      result = parse_with_assimp(path, ext, options);
    }
  } catch (const InputError& e) {
    throw InputError(where + e.what());
  }
  const MatX3f& V = result.mesh.V;
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    if (!V.row(i).allFinite())
      throw InputError(where + "vertex " + std::to_string(i) + " has a NaN or infinite coordinate");
  if (result.mesh.F.rows() == 0) throw InputError(where + "mesh has no triangle faces");
  return result;
}

}  // namespace inspire
