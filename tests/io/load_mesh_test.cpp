#include "io/load_mesh.h"

#include <gtest/gtest.h>

#include <fstream>
#include <set>

#include "core/error.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace inspire;

namespace {

fs::path temp_file(const std::string& name, const std::string& contents) {
  const fs::path dir = fs::temp_directory_path() / "inspire_load_mesh_test";
  fs::create_directories(dir);
  const fs::path p = dir / name;
  std::ofstream(p, std::ios::binary) << contents;
  return p;
}

std::string error_of(const fs::path& p) {
  try {
    load_mesh(p);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

const char* kTetraObj =
    "o tetra\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    "o quad\nv 2 0 0\nv 3 0 0\nv 3 1 0\nv 2 1 0\nf 5 6 7 8\n";

}  // namespace

TEST(LoadMesh, ObjWithTwoObjectsKeepsSourceNodes) {
  auto r = load_mesh(temp_file("two.obj", kTetraObj));
  EXPECT_EQ(r.format, "obj");
  ASSERT_EQ(r.mesh.num_faces(), 6);  // 4 triangles + quad split into 2
  ASSERT_EQ(r.mesh.face_node.size(), 6u);
  EXPECT_EQ(r.mesh.nodes.size(), 2u);
  std::set<int> nodes(r.mesh.face_node.begin(), r.mesh.face_node.end());
  EXPECT_EQ(nodes.size(), 2u);
}

TEST(LoadMesh, OffPreservesFaceOrder) {
  auto r = load_mesh(temp_file("t.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n"));
  ASSERT_EQ(r.mesh.num_faces(), 4);
  // Face 1 is (0,1,3): its vertices are the origin, x and z.
  Vec3 sum = Vec3::Zero();
  for (int k = 0; k < 3; ++k) sum += r.mesh.V.row(r.mesh.F(1, k)).transpose();
  EXPECT_NEAR(sum.x(), 1.0f, 1e-6f);
  EXPECT_NEAR(sum.y(), 0.0f, 1e-6f);
  EXPECT_NEAR(sum.z(), 1.0f, 1e-6f);
}

TEST(LoadMesh, AsciiStlAndPly) {
  const std::string stl =
      "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
  EXPECT_EQ(load_mesh(temp_file("t.stl", stl)).mesh.num_faces(), 1);
  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  EXPECT_EQ(load_mesh(temp_file("t.ply", ply)).mesh.num_faces(), 1);
}

TEST(LoadMesh, BadInputsGiveClearErrors) {
  EXPECT_NE(error_of("/nonexistent/file.obj").find("no such file"), std::string::npos);
  EXPECT_NE(error_of(temp_file("empty.obj", "")).find("empty file"), std::string::npos);
  EXPECT_NE(error_of(fs::temp_directory_path()).find("directory"), std::string::npos);
  // Not a mesh at all.
  const std::string garbage = error_of(temp_file("garbage.off", "this is not a mesh \x01\x02\x03"));
  EXPECT_FALSE(garbage.empty());
  EXPECT_NE(garbage.find("garbage.off"), std::string::npos);
  // Truncated OFF: the header promises more faces than the file has.
  EXPECT_FALSE(error_of(temp_file("trunc.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n")).empty());
  // NaN coordinate.
  const std::string nan = error_of(temp_file("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"));
  EXPECT_FALSE(nan.empty());
  // Vertices but no faces.
  EXPECT_FALSE(error_of(temp_file("nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n")).empty());
  // Binary junk with a mesh extension.
  std::string junk(4096, '\0');
  for (size_t i = 0; i < junk.size(); ++i) junk[i] = static_cast<char>((i * 7919) % 251);
  EXPECT_FALSE(error_of(temp_file("junk.glb", junk)).empty());
  // A PLY header cut before end_header (Assimp alone would never return on it).
  EXPECT_NE(error_of(temp_file("cut.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"))
                .find("end_header"),
            std::string::npos);
}

TEST(LoadMesh, FaceLimitIsEnforced) {
  LoadMeshOptions o;
  o.max_faces = 3;
  EXPECT_THROW(load_mesh(temp_file("lim.obj", kTetraObj), o), InputError);
}

TEST(LoadMesh, IsMeshFile) {
  EXPECT_TRUE(is_mesh_file("a/b.OBJ"));
  EXPECT_TRUE(is_mesh_file("x.glb"));
  EXPECT_FALSE(is_mesh_file("x_labels.txt"));
}

TEST(LoadMesh, RealLpsbModelKeepsFaceCountAndOrder) {
  auto dir = test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "../shared/data/lpsb-dev.tar.zst is absent";
  const fs::path p = *dir / "Airplane" / "61.off";
  std::ifstream in(p);
  std::string magic;
  int nv = 0, nf = 0, ne = 0;
  in >> magic >> nv >> nf >> ne;
  std::vector<Vec3> v(static_cast<size_t>(nv));
  for (auto& x : v) in >> x.x() >> x.y() >> x.z();
  auto r = load_mesh(p);
  ASSERT_EQ(r.mesh.num_faces(), nf);
  // Face order must match the file: the part labels are by face index.
  for (int f = 0; f < nf; ++f) {
    int k, a, b, c;
    in >> k >> a >> b >> c;
    if (f % 997 != 0) continue;
    const Vec3 want = v[static_cast<size_t>(a)] + v[static_cast<size_t>(b)] + v[static_cast<size_t>(c)];
    Vec3 got = Vec3::Zero();
    for (int j = 0; j < 3; ++j) got += r.mesh.V.row(r.mesh.F(f, j)).transpose();
    EXPECT_LT((want - got).norm(), 1e-4f) << "face " << f;
  }
}
