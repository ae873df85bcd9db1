// Composite export (every format loads back with its nodes and faces, in the query's units),
// mirroring, the whole assemble() pipeline, and the similarity-matrix checks behind --transform.
#include "assembly/composite.h"

#include <gtest/gtest.h>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <filesystem>
#include <functional>
#include <random>
#include <unistd.h>

#include "assembly/similarity.h"
#include "core/error.h"
#include "io/load_mesh.h"
#include "lpsb_cut.h"
#include "test_util.h"

namespace inspire {
namespace {
namespace fs = std::filesystem;

fs::path temp_dir() {
  const fs::path d = fs::temp_directory_path() / "inspire_assembly_test" / std::to_string(::getpid());
  fs::create_directories(d);
  return d;
}

struct Loaded {
  int mesh_nodes = 0;  // nodes holding at least one mesh
  long long faces = 0;
  std::vector<std::string> names;
};

Loaded load_back(const fs::path& p) {
  Assimp::Importer imp;
  const aiScene* s = imp.ReadFile(p.string(), aiProcess_Triangulate);
  Loaded l;
  if (!s) return l;
  std::function<void(const aiNode*)> walk = [&](const aiNode* n) {
    if (n->mNumMeshes > 0) {
      ++l.mesh_nodes;
      l.names.push_back(n->mName.C_Str());
      for (unsigned k = 0; k < n->mNumMeshes; ++k) l.faces += s->mMeshes[n->mMeshes[k]]->mNumFaces;
    }
    for (unsigned c = 0; c < n->mNumChildren; ++c) walk(n->mChildren[c]);
  };
  walk(s->mRootNode);
  return l;
}

Composite sample_composite() {
  Composite c;
  c.query = test::make_sphere({10, 20, 30}, 5.0f, 3);  // original units, far from the unit cube
  c.parts.push_back({"wing_left", test::make_box({15, 20, 30}, {25, 21, 32})});
  c.parts.push_back({"wing_left_mirror", test::make_box({-5, 20, 30}, {5, 21, 32})});
  c.parts.push_back({"horn", test::make_sphere({10, 26, 30}, 1.0f, 2)});
  return c;
}

TEST(Composite, EveryFormatLoadsBackWithTheSameNodesAndFaces) {
  const Composite c = sample_composite();
  long long faces = c.query.num_faces();
  for (const auto& p : c.parts) faces += p.mesh.num_faces();
  for (const char* ext : {".glb", ".gltf", ".obj", ".fbx", ".ply", ".stl"}) {
    const fs::path out = temp_dir() / (std::string("composite") + ext);
    const CompositeExportResult r = export_composite(c, out);
    EXPECT_EQ(r.nodes, 4);
    EXPECT_EQ(r.faces, faces);
    const Loaded l = load_back(out);
    EXPECT_EQ(l.faces, faces) << ext;
    if (std::string(ext) == ".glb" || std::string(ext) == ".gltf" || std::string(ext) == ".obj" ||
        std::string(ext) == ".fbx") {
      EXPECT_EQ(l.mesh_nodes, 4) << ext;
      for (const char* name : {"query", "wing_left", "wing_left_mirror", "horn"})
        EXPECT_NE(std::find(l.names.begin(), l.names.end(), name), l.names.end()) << ext << " " << name;
    }
    // Original units: the loaded composite spans what was written (not the unit cube).
    const Mesh m = load_mesh(out).mesh;
    const Vec3 lo = m.V.colwise().minCoeff(), hi = m.V.colwise().maxCoeff();
    EXPECT_NEAR(lo.x(), -5.0f, 0.05f) << ext;
    EXPECT_NEAR(hi.x(), 25.0f, 0.05f) << ext;
    EXPECT_NEAR(hi.y(), 27.0f, 0.1f) << ext;
  }
}

TEST(Composite, BadExportsThrowBeforeWriting) {
  const Composite c = sample_composite();
  const fs::path bad = temp_dir() / "composite.xyz";
  EXPECT_THROW(export_composite(c, bad), InputError);
  EXPECT_FALSE(fs::exists(bad));
  EXPECT_THROW(export_composite(c, temp_dir() / "noext"), InputError);
  EXPECT_THROW(export_composite(c, "/nonexistent_dir_inspire/x.glb"), InputError);
  Composite dup = c;
  dup.parts.push_back({"horn", test::make_box({0, 0, 0}, {1, 1, 1})});
  EXPECT_THROW(export_composite(dup, temp_dir() / "dup.glb"), InputError);
  Composite broken = c;
  broken.parts[0].mesh.F(0, 0) = 9999;
  EXPECT_THROW(export_composite(broken, temp_dir() / "broken.glb"), InputError);
  Composite empty;
  EXPECT_THROW(export_composite(empty, temp_dir() / "empty.glb"), InputError);
  EXPECT_FALSE(composite_format_supported("a.blend"));
  EXPECT_TRUE(composite_format_supported("A.GLB"));
}

TEST(Mirror, OffPlanePartsGetAReflectedOutwardCopy) {
  // A symmetric body (box centred on x = 3), a part off the plane and one on it.
  const Mesh body = test::make_box({1, 0, 0}, {5, 1, 2});
  const SymmetryPlane plane = detect_mesh_symmetry(body);
  ASSERT_TRUE(plane.found);
  const Mesh wing = test::make_sphere({6, 0.5f, 1}, 0.5f, 2);
  const MirrorResult r = mirror_part(wing, plane);
  ASSERT_TRUE(r.offered) << r.reason;
  // The copy sits where the other wing belongs, on the plane's other side.
  const Vec3 c = r.mirrored.V.colwise().mean().transpose();
  const Vec3 expect = plane.reflect(wing.V.colwise().mean().transpose());
  EXPECT_LT((c - expect).norm(), 0.05f);
  auto volume = [](const Mesh& m) {
    double v = 0;
    for (Eigen::Index f = 0; f < m.F.rows(); ++f)
      v += m.V.row(m.F(f, 0)).cast<double>().dot(m.V.row(m.F(f, 1)).cast<double>().cross(m.V.row(m.F(f, 2)).cast<double>()));
    return v;
  };
  EXPECT_GT(volume(r.mirrored) * volume(wing), 0);  // winding fixed: still outward
  // A part on the plane gets no copy, and says why.
  const MirrorResult on = mirror_part(test::make_sphere({3, 1.5f, 1}, 0.4f, 2), plane);
  EXPECT_FALSE(on.offered);
  EXPECT_FALSE(on.reason.empty());
  // No plane: no copy.
  SymmetryPlane none;
  EXPECT_FALSE(mirror_part(wing, none).offered);
  EXPECT_THROW(mirror_part(Mesh{}, plane), InputError);
}

TEST(Assemble, LpsbPartPlacedGluedMirroredAndExported) {
  const auto dir = test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "labeled library not available";
  const auto cut = test::lpsb_cut(*dir, "Airplane");
  ASSERT_TRUE(cut);
  std::mt19937_64 rng(3);
  Mesh source = cut->model;
  const Eigen::Matrix4f G = similarity_matrix(Eigen::AngleAxisf(0.7f, Vec3(1, 2, 3).normalized()).toRotationMatrix(), 1.7f, Vec3(5, -2, 8));
  transform_mesh(source, G);
  AssembleOptions o;
  o.glue = true;
  o.remesh = true;
  o.mirror = true;
  const AssembleResult r = assemble(cut->query, {{"suggestion_a", &source, cut->part_faces, std::nullopt},
                                                 {"suggestion_b", &source, cut->part_faces, G.inverse()}}, o);
  ASSERT_EQ(r.parts.size(), 2u);
  EXPECT_TRUE(r.all_confident);
  EXPECT_TRUE(r.parts[0].placed_automatically);
  EXPECT_FALSE(r.parts[1].placed_automatically);
  EXPECT_TRUE(r.parts[0].remeshed);
  EXPECT_GE(r.composite.parts.size(), 2u);
  // Placed where it came from: centroid of the automatic part near the true one.
  const Vec3 truth = cut->part.V.colwise().mean().transpose();
  const auto& p0 = r.composite.parts[0];
  EXPECT_EQ(p0.name, "suggestion_a");
  EXPECT_LT((p0.mesh.V.colwise().mean().transpose() - truth).norm(), 0.02f * cut->diag);
  const fs::path out = temp_dir() / "assembled.glb";
  const CompositeExportResult e = export_composite(r.composite, out);
  const Loaded l = load_back(out);
  EXPECT_EQ(l.mesh_nodes, e.nodes);
  EXPECT_EQ(l.faces, e.faces);
}

TEST(Assemble, BadPartsThrow) {
  const Mesh q = test::make_box({0, 0, 0}, {1, 1, 1});
  const Mesh src = test::make_box({0, 0, 0}, {1, 1, 1});
  EXPECT_THROW(assemble(q, {{"a", nullptr, {0}, std::nullopt}}), InputError);
  EXPECT_THROW(assemble(q, {{"a", &src, {}, std::nullopt}}), InputError);
  EXPECT_THROW(assemble(q, {{"a", &src, {40}, std::nullopt}}), InputError);
  EXPECT_THROW(assemble(q, {{"a", &src, {0}, std::nullopt}, {"a", &src, {1}, std::nullopt}}), InputError);
  Eigen::Matrix4f shear = Eigen::Matrix4f::Identity();
  shear(0, 1) = 0.5f;
  EXPECT_THROW(assemble(q, {{"a", &src, {0}, shear}}), InputError);
  EXPECT_THROW(assemble(Mesh{}, {{"a", &src, {0}, std::nullopt}}), InputError);
}

TEST(Similarity, ParseAndCheckTransforms) {
  const Eigen::Matrix4f m = parse_transform("0 -2 0 1  2 0 0 2  0 0 2 3  0 0 0 1");
  const SimilarityParts p = decompose_similarity(m);
  EXPECT_NEAR(p.scale, 2.0f, 1e-5f);
  EXPECT_NEAR(rotation_angle_deg(Eigen::Matrix3f::Identity(), p.rotation), 90.0f, 1e-3f);
  EXPECT_TRUE(parse_transform(format_transform(m)).isApprox(m));
  EXPECT_TRUE(parse_transform("[1,0,0,0; 0,1,0,0; 0,0,1,0; 0,0,0,1]").isIdentity());
  EXPECT_THROW(parse_transform("1 0 0 0 0 1 0 0 0 0 1 0"), InputError);             // 12 numbers
  EXPECT_THROW(parse_transform("1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 x"), InputError);     // not a number
  EXPECT_THROW(parse_transform("1 0 0 0 0 1 0 0 0 0 -1 0 0 0 0 1"), InputError);    // reflection
  EXPECT_THROW(parse_transform("1 0 0 0 0 2 0 0 0 0 1 0 0 0 0 1"), InputError);     // non-uniform scale
  EXPECT_THROW(parse_transform("1 0.5 0 0 0 1 0 0 0 0 1 0 0 0 0 1"), InputError);   // shear
  EXPECT_THROW(parse_transform("1 0 0 0 0 1 0 0 0 0 1 0 0 0 1 1"), InputError);     // projective
  EXPECT_THROW(parse_transform("0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 1"), InputError);     // singular
  EXPECT_THROW(parse_transform("nan 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"), InputError);   // NaN
  Mesh box = test::make_box({0, 0, 0}, {1, 1, 1});
  transform_mesh(box, m);
  EXPECT_NEAR(box.V.colwise().maxCoeff()(2), 5.0f, 1e-5f);
}

}  // namespace
}  // namespace inspire
