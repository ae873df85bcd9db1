#include "io/parse_mesh.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace inspire;

namespace {

fs::path temp_file(const std::string& name, const std::string& contents) {
  const fs::path dir = fs::temp_directory_path() / "inspire_parse_mesh_test";
  fs::create_directories(dir);
  const fs::path p = dir / name;
  std::ofstream(p, std::ios::binary) << contents;
  return p;
}

LoadMeshOptions in_process() {
  LoadMeshOptions o;
  o.isolate = false;
  return o;
}

std::string error_of(const fs::path& p) {
  try {
    parse_mesh_file(p, in_process());
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

void put32(std::string& s, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) s += static_cast<char>((v >> (8 * i)) & 0xff);
}

const std::string kTriPly =
    "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n4 0 1 2 3\n";

}  // namespace

TEST(ParseMesh, PlyIsOneNodeInFileOrder) {
  const LoadMeshResult r = parse_mesh_file(temp_file("quad.ply", kTriPly), in_process());
  EXPECT_EQ(r.format, "ply");
  ASSERT_EQ(r.mesh.num_faces(), 3);
  EXPECT_EQ(r.mesh.nodes, std::vector<std::string>{"node0"});
  EXPECT_EQ(r.mesh.face_node, std::vector<int>(3, 0));
  EXPECT_EQ(r.mesh.num_vertices(), 4);
  // A file that starts like PLY goes to the PLY reader whatever its name.
  EXPECT_EQ(parse_mesh_file(temp_file("quad.dat", kTriPly), in_process()).mesh.num_faces(), 3);
}

TEST(ParseMesh, HostilePlyFilesGiveOneLineErrors) {
  std::string cut = kTriPly;
  cut.resize(cut.size() - 4);
  const std::string t = error_of(temp_file("cut.ply", cut));
  EXPECT_TRUE(contains(t, "cut.ply: PLY ")) << t;
  const std::string zeros = error_of(temp_file("zeros.ply", std::string(2 << 20, '\0')));
  EXPECT_TRUE(contains(zeros, "zeros.ply: PLY file does not start with the line 'ply'")) << zeros;
  std::string half = kTriPly;
  half.replace(half.find("3 0 1 2\n"), 8, "0.5 1 2 3\n");
  EXPECT_TRUE(contains(error_of(temp_file("half.ply", half)), "'0.5'"));
  const auto t0 = std::chrono::steady_clock::now();
  const std::string big = error_of(temp_file(
      "big.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 100000000\nproperty float x\nproperty float y\n"
                 "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" +
                     std::string(100, '\x0a')));
  std::printf("PLY header declaring 1e8 vertices refused in %.3f ms\n",
              std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  EXPECT_TRUE(contains(big, "100000000")) << big;
  EXPECT_TRUE(contains(error_of(temp_file("oor.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                                     "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                                     "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n")),
                       "refers to vertex 5"));
}

TEST(ParseMesh, OffGoesToOurReaderAndItsCountsMustFitTheFile) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string e = error_of(temp_file("huge.off", "OFF\n100000000 1 0\n0 0 0\n"));
  std::printf("OFF header declaring 1e8 vertices refused in %.3f ms\n",
              std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  EXPECT_TRUE(contains(e, "huge.off: OFF header declares 100000000 vertices")) << e;
  EXPECT_TRUE(contains(error_of(temp_file("neg.off", "OFF\n-4 1 0\n0 0 0\n")), "non-negative integers"));
  EXPECT_TRUE(contains(error_of(temp_file("bin.off", "OFF BINARY\n3 1 0\n")), "binary form"));
  EXPECT_EQ(parse_mesh_file(temp_file("ok.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2"), in_process()).mesh.num_faces(), 1);
  EXPECT_EQ(parse_mesh_file(temp_file("nokey.off", "# c\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), in_process()).mesh.num_faces(), 1);
}

TEST(ParseMesh, BinaryStlFacetCountMustMatchTheSize) {
  std::string stl(80, ' ');
  put32(stl, 1);
  const float facet[12] = {0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0};
  stl.append(reinterpret_cast<const char*>(facet), sizeof facet);
  stl += std::string(2, '\0');
  EXPECT_EQ(parse_mesh_file(temp_file("one.stl", stl), in_process()).mesh.num_faces(), 1);
  const std::string e = error_of(temp_file("extra.stl", stl + "xx"));
  EXPECT_TRUE(contains(e, "extra.stl: binary STL header declares 1 facets, which take 134 bytes, but the file has 136")) << e;
  std::string lying = stl;
  lying[80] = '\xff';
  lying[81] = '\xff';
  lying[82] = '\xff';
  lying[83] = '\xff';
  EXPECT_TRUE(contains(error_of(temp_file("lying.stl", lying)), "4294967295 facets"));
  std::string solid = stl;
  solid.replace(0, 5, "solid");
  EXPECT_EQ(parse_mesh_file(temp_file("solid_binary.stl", solid), in_process()).mesh.num_faces(), 1);
  EXPECT_TRUE(contains(error_of(temp_file("solid_extra.stl", solid + "xx")), "binary STL header declares 1 facets"));
  EXPECT_TRUE(contains(error_of(temp_file("tiny.stl", "abc")), "not an STL file"));
}

TEST(ParseMesh, GlbChunkLengthsMustFitTheFile) {
  std::string g = "glTF";
  put32(g, 2);
  put32(g, 36);
  put32(g, 0xfffffff0u);  // a JSON chunk of 4 GB
  put32(g, 0x4E4F534A);
  g += "{}              ";
  EXPECT_TRUE(contains(error_of(temp_file("huge.glb", g)), "huge.glb: GLB JSON chunk declares 4294967280 bytes"));
  std::string v1 = g;
  v1[4] = 1;
  EXPECT_TRUE(contains(error_of(temp_file("v1.glb", v1)), "GLB version 1"));
}

TEST(ParseMesh, NotARegularFile) {
  const fs::path fifo = fs::temp_directory_path() / "inspire_parse_mesh_test" / "fifo.obj";
  fs::create_directories(fifo.parent_path());
  fs::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_TRUE(contains(error_of(fifo), "not a regular file"));
  EXPECT_TRUE(contains(error_of("/dev/null"), "not a regular file"));
}

// Every PLY of the broad shape set (build/data/shapes, from ../shared/data/shapes-dev.tar.zst)
// loads, among them three whose first binary byte after end_header is whitespace.
TEST(ParseMesh, EveryPlyOfTheBroadSetLoads) {
  const fs::path root = fs::path(INSPIRE_BINARY_DIR) / "data" / "shapes";
  if (!fs::is_directory(root))
    GTEST_SKIP() << root << " is absent (tar --zstd -xf ../shared/data/shapes-dev.tar.zst -C build/data)";
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.path().extension() == ".ply") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  const auto t0 = std::chrono::steady_clock::now();
  long long faces = 0;
  for (const fs::path& f : files) {
    try {
      faces += parse_mesh_file(f, in_process()).mesh.num_faces();
    } catch (const InputError& e) {
      ADD_FAILURE() << e.what();
    }
  }
  std::printf("%zu PLY files, %lld faces, loaded in %.2f s\n", files.size(), faces,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  EXPECT_GE(files.size(), 1000u);
  // Models Assimp 5.2 read shifted and refused; all their faces are triangles, as many as declared.
  for (const auto& [name, nf] : {std::pair{"Door/D01155.ply", 183}, {"Door/m1726.ply", 183}, {"Humanoid/m241.ply", 874}}) {
    if (!fs::exists(root / name)) continue;
    EXPECT_EQ(parse_mesh_file(root / name, in_process()).mesh.num_faces(), nf) << name;
  }
}

// Every OFF of the labeled library reads through our OFF reader with the face count its header
// declares (all triangles): the part labels go by face index.
TEST(ParseMesh, EveryOffOfTheLabeledLibraryKeepsItsFaceCount) {
  const auto dir = test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "../shared/data/lpsb-dev.tar.zst is absent";
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(*dir)) {
    if (e.path().extension() != ".off") continue;
    std::ifstream in(e.path());
    std::string magic;
    long long nv = 0, nf = 0;
    in >> magic >> nv >> nf;
    const LoadMeshResult r = parse_mesh_file(e.path(), in_process());
    EXPECT_EQ(r.mesh.num_faces(), nf) << e.path();
    EXPECT_EQ(r.dropped_faces, 0) << e.path();
    EXPECT_EQ(r.mesh.nodes, std::vector<std::string>{"<OFFRoot>"});
    ++files;
  }
  EXPECT_GE(files, 300);
}

namespace {

std::string base64(const std::string& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < in.size(); i += 3) {
    const std::uint32_t n = (static_cast<std::uint8_t>(in[i]) << 16) |
                            (i + 1 < in.size() ? static_cast<std::uint8_t>(in[i + 1]) << 8 : 0) |
                            (i + 2 < in.size() ? static_cast<std::uint8_t>(in[i + 2]) : 0);
    out += k[(n >> 18) & 63];
    out += k[(n >> 12) & 63];
    out += i + 1 < in.size() ? k[(n >> 6) & 63] : '=';
    out += i + 2 < in.size() ? k[n & 63] : '=';
  }
  return out;
}

template <class T>
void put_all(std::string& s, std::initializer_list<T> values) {
  for (T v : values) s.append(reinterpret_cast<const char*>(&v), sizeof v);
}

// A rigged character in miniature, as the astronauts of ultimate_space_pack are made: a body
// triangle skinned to a "Hand" joint, modelled with the joint at x = 2 (inverse bind matrix:
// translate -2), and the joint now posed at x = 5; a "Pistol" triangle is a rigid child of the
// hand node, 1 above it. Shown as a viewer shows it, the body sits 3 further along x than its
// stored vertices, and the pistol at the hand, (5, 1, 0) + its vertices.
std::string skinned_gltf() {
  std::string bin;
  put_all<float>(bin, {2, 0, 0, 2.5f, 0, 0, 2, 0.5f, 0});           // 0: body positions (36 bytes)
  put_all<std::uint8_t>(bin, {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0});  // 36: joints (12)
  put_all<float>(bin, {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0});         // 48: weights (48)
  put_all<float>(bin, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, -2, 0, 0, 1});  // 96: inverse bind (64)
  put_all<float>(bin, {0, 0, 0, 0.1f, 0, 0, 0, 0, 0.1f});           // 160: pistol positions (36)
  return R"({"asset": {"version": "2.0"},
  "buffers": [{"byteLength": )" + std::to_string(bin.size()) + R"(, "uri": "data:application/octet-stream;base64,)" +
         base64(bin) + R"("}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 12},
                  {"buffer": 0, "byteOffset": 48, "byteLength": 48}, {"buffer": 0, "byteOffset": 96, "byteLength": 64},
                  {"buffer": 0, "byteOffset": 160, "byteLength": 36}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [2, 0, 0], "max": [2.5, 0.5, 0]},
                {"bufferView": 1, "componentType": 5121, "count": 3, "type": "VEC4"},
                {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC4"},
                {"bufferView": 3, "componentType": 5126, "count": 1, "type": "MAT4"},
                {"bufferView": 4, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [0.1, 0, 0.1]}],
  "meshes": [{"name": "BodyMesh", "primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2}}]},
             {"name": "PistolMesh", "primitives": [{"attributes": {"POSITION": 4}}]}],
  "skins": [{"joints": [2], "inverseBindMatrices": 3}],
  "nodes": [{"name": "Body", "mesh": 0, "skin": 0}, {"name": "Root", "children": [2]},
            {"name": "Hand", "translation": [5, 0, 0], "children": [3]},
            {"name": "Pistol", "translation": [0, 1, 0], "mesh": 1}],
  "scenes": [{"nodes": [0, 1]}], "scene": 0})";
}

// The faces of node `name` (their vertices, de-duplicated by index).
std::vector<Vec3> vertices_of_node(const Mesh& m, const std::string& name) {
  const auto it = std::find(m.nodes.begin(), m.nodes.end(), name);
  if (it == m.nodes.end()) return {};
  const int node = static_cast<int>(it - m.nodes.begin());
  std::vector<int> ids;
  for (int f = 0; f < m.num_faces(); ++f)
    if (m.face_node[static_cast<std::size_t>(f)] == node)
      for (int k = 0; k < 3; ++k) ids.push_back(m.F(f, k));
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  std::vector<Vec3> out;
  for (int i : ids) out.push_back(m.V.row(i).transpose());
  return out;
}

bool has_point(const std::vector<Vec3>& pts, const Vec3& p) {
  return std::any_of(pts.begin(), pts.end(), [&](const Vec3& q) { return (q - p).norm() < 1e-4f; });
}

}  // namespace

// The astronauts' floating pistol: their body is a skinned mesh whose stored vertices are the
// bind (T) pose, while the pistol hangs from the posed hand bone. The skin must be applied.
TEST(ParseMesh, SkinnedMeshIsPosedByItsJointsAndRigidChildrenFollowTheirBone) {
  const LoadMeshResult r = parse_mesh_file(temp_file("rigged.gltf", skinned_gltf()), in_process());
  const std::vector<Vec3> body = vertices_of_node(r.mesh, "Body");
  const std::vector<Vec3> pistol = vertices_of_node(r.mesh, "Pistol");
  ASSERT_EQ(body.size(), 3u);
  ASSERT_EQ(pistol.size(), 3u);
  for (const Vec3& p : {Vec3(5, 0, 0), Vec3(5.5f, 0, 0), Vec3(5, 0.5f, 0)}) EXPECT_TRUE(has_point(body, p)) << p.transpose();
  for (const Vec3& p : {Vec3(5, 1, 0), Vec3(5.1f, 1, 0), Vec3(5, 1, 0.1f)}) EXPECT_TRUE(has_point(pistol, p)) << p.transpose();
  EXPECT_EQ(r.up_axis, 1);  // glTF: +Y by the specification
}

// A minimal ASCII FBX (7.4) box of 1 x 2 x 4 along x, y, z whose global settings say Z is up.
std::string z_up_fbx() {
  std::string v, idx;
  for (int k = 0; k < 8; ++k)
    v += (k ? "," : "") + std::to_string(k & 1 ? 1 : 0) + "," + std::to_string(k & 2 ? 2 : 0) + "," + std::to_string(k & 4 ? 4 : 0);
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (int q = 0; q < 6; ++q)
    for (int c = 0; c < 4; ++c) idx += (q || c ? "," : "") + std::to_string(c == 3 ? -quads[q][c] - 1 : quads[q][c]);
  return "; FBX 7.4.0 project file\nFBXHeaderExtension:  {\n\tFBXHeaderVersion: 1003\n\tFBXVersion: 7400\n}\n"
         "GlobalSettings:  {\n\tVersion: 1000\n\tProperties70:  {\n"
         "\t\tP: \"UpAxis\", \"int\", \"Integer\", \"\",2\n\t\tP: \"UpAxisSign\", \"int\", \"Integer\", \"\",1\n"
         "\t\tP: \"FrontAxis\", \"int\", \"Integer\", \"\",1\n\t\tP: \"FrontAxisSign\", \"int\", \"Integer\", \"\",-1\n"
         "\t\tP: \"CoordAxis\", \"int\", \"Integer\", \"\",0\n\t\tP: \"CoordAxisSign\", \"int\", \"Integer\", \"\",1\n"
         "\t\tP: \"UnitScaleFactor\", \"double\", \"Number\", \"\",1\n\t}\n}\n"
         "Objects:  {\n\tGeometry: 1000, \"Geometry::box\", \"Mesh\" {\n\t\tVertices: *24 {\n\t\t\ta: " + v +
         "\n\t\t}\n\t\tPolygonVertexIndex: *24 {\n\t\t\ta: " + idx +
         "\n\t\t}\n\t}\n\tModel: 2000, \"Model::box\", \"Mesh\" {\n\t\tVersion: 232\n\t}\n}\n"
         "Connections:  {\n\tC: \"OO\",1000,2000\n\tC: \"OO\",2000,0\n}\n";
}

TEST(ParseMesh, UpAxisComesFromTheFormatOrItsMetadata) {
  const LoadMeshResult fbx = parse_mesh_file(temp_file("z_up.fbx", z_up_fbx()), in_process());
  EXPECT_EQ(fbx.mesh.num_faces(), 12);
  EXPECT_EQ(fbx.up_axis, 2);
  EXPECT_EQ(fbx.up_sign, 1);
  std::string y_up = z_up_fbx();
  y_up.replace(y_up.find("\"UpAxis\", \"int\", \"Integer\", \"\",2"), 32, "\"UpAxis\", \"int\", \"Integer\", \"\",1");
  EXPECT_EQ(parse_mesh_file(temp_file("y_up.fbx", y_up), in_process()).up_axis, 1);
  // OBJ says nothing about its up axis.
  EXPECT_EQ(parse_mesh_file(temp_file("tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"), in_process()).up_axis, -1);
}
