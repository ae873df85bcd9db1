#include "io/companion_io.h"

#include <assimp/Importer.hpp>
#include <assimp/scene.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/parse_mesh.h"

namespace fs = std::filesystem;
using namespace inspire;

namespace {

// A fresh folder <tmp>/inspire_companion_test/<name>/models (its parent holds "outside" files).
fs::path fresh_dir(const std::string& name) {
  const fs::path base = fs::temp_directory_path() / "inspire_companion_test" / name;
  fs::remove_all(base);
  fs::create_directories(base / "models");
  return base / "models";
}

void write(const fs::path& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

void put32(std::string& s, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) s += static_cast<char>((v >> (8 * i)) & 0xff);
}

// 36 bytes: the three corners of one triangle as float32 xyz.
std::string triangle_bytes() {
  std::string b;
  const float xyz[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  b.append(reinterpret_cast<const char*>(xyz), sizeof xyz);
  return b;
}

// glTF JSON of one triangle whose positions live in the last of `buffers_json`.
std::string gltf_json(const std::string& buffers_json, int buffer = 0) {
  return R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0,"name":"tri"}],)"
         R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
         R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],)"
         R"("bufferViews":[{"buffer":)" + std::to_string(buffer) + R"(,"byteLength":36}],"buffers":[)" + buffers_json + "]}";
}

// A GLB: its JSON chunk, then a BIN chunk when `bin` is not empty.
std::string glb(std::string json, const std::string& bin = "") {
  while (json.size() % 4) json += ' ';
  std::string body = bin;
  while (body.size() % 4) body += '\0';
  std::string s = "glTF";
  put32(s, 2);
  put32(s, static_cast<std::uint32_t>(12 + 8 + json.size() + (bin.empty() ? 0 : 8 + body.size())));
  put32(s, static_cast<std::uint32_t>(json.size()));
  put32(s, 0x4E4F534A);  // JSON
  s += json;
  if (!bin.empty()) {
    put32(s, static_cast<std::uint32_t>(body.size()));
    put32(s, 0x004E4942);  // BIN
    s += body;
  }
  return s;
}

std::string external(const std::string& uri) { return R"({"byteLength":36,"uri":")" + uri + R"("})"; }

// A GLB whose triangle lives in an external file: in a GLB, buffer 0 is the BIN chunk, so the
// external one is buffer 1 (as a hostile file would have it).
std::string glb_external(const std::string& uri) {
  return glb(gltf_json(R"({"byteLength":4},)" + external(uri), 1), std::string(4, '\0'));
}

std::string error_of(const fs::path& p, CompanionFiles c = CompanionFiles::kSameFolder) {
  LoadMeshOptions o;
  o.companions = c;
  o.isolate = false;
  try {
    parse_mesh_file(p, o);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

int faces_of(const fs::path& p, CompanionFiles c = CompanionFiles::kSameFolder) {
  LoadMeshOptions o;
  o.companions = c;
  o.isolate = false;
  return parse_mesh_file(p, o).mesh.num_faces();
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

}  // namespace

TEST(CompanionIO, GlbBufferOutsideItsFolderIsRefusedWithOurMessage) {
  const fs::path dir = fresh_dir("glb_outside");
  const fs::path up = dir / "up.glb";
  write(up, glb_external("../../../../etc/passwd"));
  const std::string e = error_of(up);
  EXPECT_TRUE(contains(e, up.string() + ": refers to '../../../../etc/passwd' outside its folder; refused")) << e;

  const fs::path abs = dir / "abs.glb";
  write(abs, glb_external("/etc/passwd"));
  const std::string a = error_of(abs);
  EXPECT_TRUE(contains(a, abs.string() + ": refers to the absolute path '/etc/passwd'")) << a;
  EXPECT_TRUE(contains(a, "refused")) << a;
  // Uploads (open only themselves) are refused the same way.
  EXPECT_TRUE(contains(error_of(up, CompanionFiles::kNone), "refused"));
  EXPECT_TRUE(contains(error_of(abs, CompanionFiles::kNone), "refused"));
}

TEST(CompanionIO, GltfWithBinInItsFolderLoadsButNotWhenItMayOpenOnlyItself) {
  const fs::path dir = fresh_dir("gltf_bin");
  write(dir / "tri.bin", triangle_bytes());
  fs::create_directories(dir / "buffers");
  write(dir / "buffers" / "tri.bin", triangle_bytes());
  write(dir / "tri.gltf", gltf_json(external("tri.bin")));
  write(dir / "sub.gltf", gltf_json(external("buffers/tri.bin")));
  write(dir / "ext.glb", glb_external("tri.bin"));
  EXPECT_EQ(faces_of(dir / "tri.gltf"), 1);
  EXPECT_EQ(faces_of(dir / "sub.gltf"), 1);
  EXPECT_EQ(faces_of(dir / "ext.glb"), 1);
  const std::string e = error_of(dir / "ext.glb", CompanionFiles::kNone);
  EXPECT_TRUE(contains(e, "ext.glb: refers to another file 'tri.bin', and this file may open only itself; refused")) << e;
}

TEST(CompanionIO, EmbeddedBuffersNeedNoOtherFile) {
  const fs::path dir = fresh_dir("embedded");
  write(dir / "bin.glb", glb(gltf_json(R"({"byteLength":36})"), triangle_bytes()));
  EXPECT_EQ(faces_of(dir / "bin.glb", CompanionFiles::kNone), 1);
  // A data: URI holding the same 36 bytes, base64.
  const std::string b64 = "AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA";
  write(dir / "data.gltf", gltf_json(R"({"byteLength":36,"uri":"data:application/octet-stream;base64,)" + b64 + R"("})"));
  EXPECT_EQ(faces_of(dir / "data.gltf", CompanionFiles::kNone), 1);
}

TEST(CompanionIO, LinksOutOfTheFolderDevicesAndFifosAreRefused) {
  const fs::path dir = fresh_dir("links");
  write(dir.parent_path() / "outside.bin", triangle_bytes());
  write(dir / "inside.bin", triangle_bytes());
  fs::create_symlink("../outside.bin", dir / "out_link.bin");
  fs::create_symlink("inside.bin", dir / "in_link.bin");
  fs::create_symlink("/dev/zero", dir / "zero.bin");
  ASSERT_EQ(::mkfifo((dir / "fifo.bin").c_str(), 0600), 0);
  fs::create_directories(dir / "folder.bin");
  for (const char* name : {"out_link", "in_link", "zero", "fifo", "folder"})
    write(dir / (std::string(name) + ".gltf"), gltf_json(external(std::string(name) + ".bin")));
  EXPECT_TRUE(contains(error_of(dir / "out_link.gltf"), "refers to 'out_link.bin', which leads outside its folder; refused"));
  EXPECT_EQ(faces_of(dir / "in_link.gltf"), 1);
  EXPECT_TRUE(contains(error_of(dir / "zero.gltf"), "leads outside its folder; refused"));
  EXPECT_TRUE(contains(error_of(dir / "fifo.gltf"), "refers to 'fifo.bin', which is not a regular file; refused"));
  EXPECT_TRUE(contains(error_of(dir / "folder.gltf"), "which is not a regular file; refused"));
  // A missing companion is Assimp's ordinary error, not a refusal.
  write(dir / "missing.gltf", gltf_json(external("missing.bin")));
  const std::string m = error_of(dir / "missing.gltf");
  EXPECT_FALSE(m.empty());
  EXPECT_FALSE(contains(m, "refused")) << m;
}

TEST(CompanionIO, ObjLoadsItsMtlFromItsFolderButNeverFromOutside) {
  const fs::path dir = fresh_dir("obj");
  const std::string mesh = "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n";
  write(dir / "red.mtl", "newmtl red\nKd 1 0 0\n");
  write(dir / "in.obj", "mtllib red.mtl\n" + mesh);
  write(dir.parent_path() / "x.mtl", "newmtl red\nKd 0 1 0\n");
  write(dir / "out.obj", "mtllib ../x.mtl\n" + mesh);
  EXPECT_EQ(faces_of(dir / "in.obj"), 1);
  EXPECT_EQ(faces_of(dir / "out.obj"), 1);  // Assimp goes on without a material library

  // Through the file system itself: the in-folder .mtl is read, the outside one refused.
  const auto materials = [](const fs::path& obj, std::vector<std::string>& refusals) {
    Assimp::Importer importer;
    auto* io = new CompanionIOSystem(obj, CompanionFiles::kSameFolder);
    importer.SetIOHandler(io);
    const aiScene* s = importer.ReadFile(obj.string(), 0);
    refusals = io->refusals();
    std::vector<std::string> names;
    for (unsigned i = 0; s && i < s->mNumMaterials; ++i) {
      aiString n;
      s->mMaterials[i]->Get(AI_MATKEY_NAME, n);
      aiColor4D kd;
      if (s->mMaterials[i]->Get(AI_MATKEY_COLOR_DIFFUSE, kd) == AI_SUCCESS && kd.g == 1.0f) names.push_back("outside");
      names.emplace_back(n.C_Str());
    }
    return names;
  };
  std::vector<std::string> refusals;
  const auto in = materials(dir / "in.obj", refusals);
  EXPECT_TRUE(refusals.empty());
  EXPECT_NE(std::find(in.begin(), in.end(), "red"), in.end());
  const auto out = materials(dir / "out.obj", refusals);
  ASSERT_FALSE(refusals.empty());
  EXPECT_EQ(refusals.front(), "refers to '../x.mtl' outside its folder; refused");
  EXPECT_EQ(std::find(out.begin(), out.end(), "outside"), out.end());
}

TEST(CompanionIO, FileSystemRulesDirectly) {
  const fs::path dir = fresh_dir("rules");
  write(dir / "m.obj", "v 0 0 0\n");
  write(dir / "ok.mtl", "\n");
  const std::string prefix = dir.string() + "/";
  CompanionIOSystem same(dir / "m.obj", CompanionFiles::kSameFolder);
  EXPECT_TRUE(same.Exists((dir / "m.obj").c_str()));
  EXPECT_TRUE(same.Exists((prefix + "ok.mtl").c_str()));
  EXPECT_FALSE(same.Exists((prefix + "nothing.mtl").c_str()));
  EXPECT_TRUE(same.refusals().empty());
  EXPECT_FALSE(same.Exists((prefix + "sub/../ok.mtl").c_str()));
  EXPECT_FALSE(same.Exists((prefix + "/etc/passwd").c_str()));
  EXPECT_FALSE(same.Exists("/etc/passwd"));
  // Assimp's retry of the folder + '/' + a piece of an earlier request is no new refusal.
  EXPECT_FALSE(same.Exists((prefix + "/passwd").c_str()));
  ASSERT_EQ(same.refusals().size(), 3u);
  EXPECT_EQ(same.refusals()[0], "refers to 'sub/../ok.mtl' outside its folder; refused");
  EXPECT_EQ(same.refusals()[1], "refers to the absolute path '/etc/passwd' outside its folder; refused");
  EXPECT_EQ(same.refusals()[2], "refers to the absolute path '/etc/passwd' outside its folder; refused");
  Assimp::IOStream* s = same.Open((prefix + "ok.mtl").c_str(), "rb");
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->FileSize(), 1u);
  same.Close(s);
  EXPECT_EQ(same.Open((prefix + "ok.mtl").c_str(), "wb"), nullptr);
  CompanionIOSystem none(dir / "m.obj", CompanionFiles::kNone);
  EXPECT_TRUE(none.Exists((dir / "m.obj").c_str()));
  EXPECT_FALSE(none.Exists((prefix + "ok.mtl").c_str()));
  EXPECT_EQ(none.Open((prefix + "ok.mtl").c_str()), nullptr);
  EXPECT_EQ(none.refusals().size(), 2u);
}
