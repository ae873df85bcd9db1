#include "io/export_mesh.h"

#include <assimp/Exporter.hpp>
#include <assimp/material.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cctype>
#include <map>
#include <memory>

#include "core/error.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

// FBX goes out as ASCII FBX 7.4: Assimp 5.2's binary FBX writer drops the null records that
// close every node (assimp issue #4686), so its binary files are unreadable (Assimp itself stops
// with "FBX-Tokenize ... block offset is out of range"). Maya, 3ds Max and Assimp read the ASCII
// form; Blender's importer only takes binary FBX (use GLB there).
const char* exporter_id(std::string ext) {
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  static const std::map<std::string, const char*> ids = {{".glb", "glb2"}, {".gltf", "gltf2"}, {".obj", "obj"},
                                                          {".fbx", "fbxa"}, {".ply", "ply"},    {".stl", "stl"}};
  auto it = ids.find(ext);
  return it == ids.end() ? nullptr : it->second;
}

}  // namespace

Mesh extract_faces(const Mesh& mesh, const std::vector<int>& faces) {
  Mesh out;
  std::vector<int> remap(static_cast<std::size_t>(mesh.num_vertices()), -1);
  std::vector<Vec3> verts;
  out.F.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t k = 0; k < faces.size(); ++k)
    for (int j = 0; j < 3; ++j) {
      const int v = mesh.F(faces[k], j);
      int& r = remap[static_cast<std::size_t>(v)];
      if (r < 0) {
        r = static_cast<int>(verts.size());
        verts.push_back(mesh.V.row(v));
      }
      out.F(static_cast<Eigen::Index>(k), j) = r;
    }
  out.V.resize(static_cast<Eigen::Index>(verts.size()), 3);
  for (std::size_t i = 0; i < verts.size(); ++i) out.V.row(static_cast<Eigen::Index>(i)) = verts[i];
  out.nodes = {"part"};
  out.face_node.assign(faces.size(), 0);
  return out;
}

void export_meshes(const std::vector<ExportPart>& parts, const fs::path& path) {
  const char* id = exporter_id(path.extension().string());
  if (!id)
    throw InputError(path.string() + ": no exporter for extension '" + path.extension().string() +
                     "' (use .glb, .gltf, .obj, .fbx, .ply or .stl)");
  if (parts.empty()) throw InputError(path.string() + ": nothing to export");
  // The scene owns everything it points to (aiScene's destructor frees meshes, materials, nodes).
  auto scene = std::make_unique<aiScene>();
  const unsigned n = static_cast<unsigned>(parts.size());
  scene->mRootNode = new aiNode("root");
  scene->mNumMeshes = n;
  scene->mMeshes = new aiMesh*[n];
  scene->mNumMaterials = n;
  scene->mMaterials = new aiMaterial*[n];
  scene->mRootNode->mNumChildren = n;
  scene->mRootNode->mChildren = new aiNode*[n];
  for (unsigned i = 0; i < n; ++i) {
    const Mesh& m = *parts[i].mesh;
    auto* mat = new aiMaterial();
    aiString mname(parts[i].name + "_material");
    mat->AddProperty(&mname, AI_MATKEY_NAME);
    aiColor4D c(parts[i].color.x(), parts[i].color.y(), parts[i].color.z(), 1.0f);
    mat->AddProperty(&c, 1, AI_MATKEY_COLOR_DIFFUSE);
    scene->mMaterials[i] = mat;
    auto* am = new aiMesh();
    am->mName = aiString(parts[i].name);
    am->mMaterialIndex = i;
    am->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
    am->mNumVertices = static_cast<unsigned>(m.num_vertices());
    am->mVertices = new aiVector3D[am->mNumVertices];
    for (unsigned v = 0; v < am->mNumVertices; ++v) am->mVertices[v] = aiVector3D(m.V(v, 0), m.V(v, 1), m.V(v, 2));
    am->mNumFaces = static_cast<unsigned>(m.num_faces());
    am->mFaces = new aiFace[am->mNumFaces];
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      aiFace& face = am->mFaces[f];
      face.mNumIndices = 3;
      face.mIndices = new unsigned[3];
      for (int j = 0; j < 3; ++j) face.mIndices[j] = static_cast<unsigned>(m.F(f, j));
    }
    scene->mMeshes[i] = am;
    auto* node = new aiNode(parts[i].name);
    node->mParent = scene->mRootNode;
    node->mNumMeshes = 1;
    node->mMeshes = new unsigned[1]{i};
    scene->mRootNode->mChildren[i] = node;
  }
  Assimp::Exporter exporter;
  if (exporter.Export(scene.get(), id, path.string()) != AI_SUCCESS)
    throw InputError(path.string() + ": export failed (" + std::string(exporter.GetErrorString()) + ")");
}

}  // namespace inspire
