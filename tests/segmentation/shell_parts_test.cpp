// Segments from the artist's shells (segmentation/shell_parts.h): synthetic multi-shell models
// built in code, and a real game asset made of separate shells (the spaceships pack's Striker).
#include "segmentation/shell_parts.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <numeric>
#include <set>

#include "descriptors/shape_diameter.h"
#include "geometry/normalize.h"
#include "io/load_mesh.h"
#include "sampling/sample_surface.h"
#include "segmentation/segment_mesh.h"
#include "test_util.h"

using namespace inspire;
using test::make_box;

namespace {

// Hull, two wings, a fin, and a small antenna box just above the hull's top beside the fin
// (0.02 from the hull, 0.03 from the fin).
Mesh toy_ship() {
  Mesh m = make_box(Vec3(-0.5f, -0.3f, -2), Vec3(0.5f, 0.3f, 2));
  m = test::merge(m, make_box(Vec3(0.5f, -0.05f, -0.5f), Vec3(2.5f, 0.05f, 0.5f)));
  m = test::merge(m, make_box(Vec3(-2.5f, -0.05f, -0.5f), Vec3(-0.5f, 0.05f, 0.5f)));
  m = test::merge(m, make_box(Vec3(-0.05f, 0.3f, 1.0f), Vec3(0.05f, 1.2f, 1.8f)));
  m = test::merge(m, make_box(Vec3(0.08f, 0.32f, 1.4f), Vec3(0.12f, 0.36f, 1.44f)));
  return m;
}

// The segment most of faces [first, first + count) are in.
int majority(const std::vector<int>& seg, int first, int count) {
  std::map<int, int> n;
  for (int f = first; f < first + count; ++f) ++n[seg[static_cast<std::size_t>(f)]];
  return std::max_element(n.begin(), n.end(), [](auto& a, auto& b) { return a.second < b.second; })->first;
}

ShellPartsOptions on() {
  ShellPartsOptions o;
  o.enabled = true;
  return o;
}

}  // namespace

TEST(ShellParts, EveryLargerShellIsAPartAndCrumbsJoinTheNearest) {
  const Mesh m = toy_ship();
  const FaceGraph g = build_face_graph(m);
  ASSERT_EQ(g.num_pieces, 5);
  const ShellPartsResult r = shell_parts(m, g, std::vector<int>(static_cast<std::size_t>(m.num_faces()), 0), on());
  ASSERT_TRUE(r.applied);
  EXPECT_EQ(r.shells, 5);
  EXPECT_EQ(r.parts, 4);
  EXPECT_EQ(r.num_segments, 4);
  std::set<int> parts;
  for (int s = 0; s < 4; ++s) parts.insert(majority(r.face_segment, 12 * s, 12));
  EXPECT_EQ(parts.size(), 4u);  // hull, both wings and the fin apart
  EXPECT_EQ(majority(r.face_segment, 48, 12), majority(r.face_segment, 0, 12));  // the antenna goes with the hull
  for (int f = 0; f < m.num_faces(); ++f) EXPECT_EQ(r.face_segment[static_cast<std::size_t>(f)], majority(r.face_segment, f / 12 * 12, 12));
  EXPECT_EQ(split_shell_share(g, r.face_segment, 0.01), 0.0);
  // Off by default in the options (segment_mesh turns it on through SegmentationOptions).
  ShellPartsOptions off;
  off.enabled = false;
  EXPECT_FALSE(shell_parts(m, g, r.face_segment, off).applied);
}

TEST(ShellParts, ACrumbPrefersAShellOfItsOwnNode) {
  Mesh m = toy_ship();
  m.nodes = {"body", "fin"};
  m.face_node.assign(static_cast<std::size_t>(m.num_faces()), 0);
  for (int f = 36; f < 60; ++f) m.face_node[static_cast<std::size_t>(f)] = 1;  // fin and antenna
  const FaceGraph g = build_face_graph(m);
  const std::vector<int> sdf(static_cast<std::size_t>(m.num_faces()), 0);
  const ShellPartsResult r = shell_parts(m, g, sdf, on());
  ASSERT_TRUE(r.applied);
  EXPECT_EQ(majority(r.face_segment, 48, 12), majority(r.face_segment, 36, 12));
  ShellPartsOptions strict = on();
  strict.node_slack = 1.0f;  // nearest shell only
  const ShellPartsResult n = shell_parts(m, g, sdf, strict);
  EXPECT_EQ(majority(n.face_segment, 48, 12), majority(n.face_segment, 0, 12));
}

TEST(ShellParts, OneShellOrAFragmentedSoupKeepsTheSdfSegments) {
  const Mesh box = make_box(Vec3(0, 0, 0), Vec3(1, 2, 3));
  std::vector<int> sdf(12, 0);
  for (int f = 6; f < 12; ++f) sdf[static_cast<std::size_t>(f)] = 1;
  const ShellPartsResult one = shell_parts(box, build_face_graph(box), sdf, on());
  EXPECT_FALSE(one.applied);
  EXPECT_EQ(one.face_segment, sdf);
  // 200 boxes of 0.5% each: no shell reaches min_shell_share, the soup is fragments.
  Mesh soup;
  for (int k = 0; k < 200; ++k) {
    const Vec3 lo(static_cast<float>(k % 20), static_cast<float>(k / 20), 0);
    soup = k == 0 ? make_box(lo, lo + Vec3::Constant(0.5f)) : test::merge(soup, make_box(lo, lo + Vec3::Constant(0.5f)));
  }
  const FaceGraph g = build_face_graph(soup);
  EXPECT_EQ(g.num_pieces, 200);
  EXPECT_FALSE(shell_parts(soup, g, std::vector<int>(static_cast<std::size_t>(soup.num_faces()), 0), on()).applied);
}

TEST(ShellParts, ALargeOrganicShellKeepsItsSdfSegmentsInside) {
  // A body (sphere, most of the area) cut in two by SDF, with two small boxes beside it.
  Mesh m = test::make_sphere(Vec3(0, 0, 0), 1.0f, 3);
  const int body = m.num_faces();
  m = test::merge(m, make_box(Vec3(1.0f, -0.1f, -0.1f), Vec3(1.4f, 0.1f, 0.1f)));
  m = test::merge(m, make_box(Vec3(-1.4f, -0.1f, -0.1f), Vec3(-1.0f, 0.1f, 0.1f)));
  std::vector<int> sdf(static_cast<std::size_t>(m.num_faces()), 2);
  for (int f = 0; f < body; ++f) sdf[static_cast<std::size_t>(f)] = m.V(m.F(f, 0), 1) > 0 ? 0 : 1;
  const FaceGraph g = build_face_graph(m);
  const ShellPartsResult r = shell_parts(m, g, sdf, on());
  ASSERT_TRUE(r.applied);
  EXPECT_EQ(r.num_segments, 4);  // the body's two SDF segments and each box
  std::set<int> body_segments(r.face_segment.begin(), r.face_segment.begin() + body);
  EXPECT_EQ(body_segments.size(), 2u);
  EXPECT_NE(majority(r.face_segment, body, 12), majority(r.face_segment, body + 12, 12));
  EXPECT_GT(split_shell_share(g, r.face_segment, 0.01), 0.0);  // the body is split on purpose
}

// A game asset made of separate shells: the spaceships pack's Striker (115 shells; wings, hull,
// guns and engines are each their own) segments into several parts, the wings apart from the
// hull, and no larger shell is split between segments.
TEST(ShellParts, StrikerSegmentsAlongItsShells) {
  const auto assets = test::shared_data_dir("assets", "assets-cc0.tar.zst");
  if (!assets) GTEST_SKIP() << "game assets absent";
  const auto file = *assets / "spaceships_pack" / "Striker.glb";
  ASSERT_TRUE(std::filesystem::exists(file));
  // As indexing does it (library/analyze): unit cube, 3000 samples with SDF, segmentation.
  Mesh m = load_mesh(file).mesh;
  normalize_to_unit_cube(m);
  SampleSet samples = sample_surface(m, {});
  compute_shape_diameter(m, samples, {});
  SegmentationOptions so;
  so.shells.enabled = true;
  const SegmentationResult r = segment_mesh(m, samples, so);
  EXPECT_TRUE(r.shell_parts);
  const FaceGraph g = build_face_graph(m);
  EXPECT_GT(g.num_pieces, 50);
  const std::vector<int>& seg = r.face_segment;
  std::set<int> distinct(seg.begin(), seg.end());
  EXPECT_GE(distinct.size(), 4u);
  EXPECT_LT(split_shell_share(g, seg, 0.01), 0.1);
  // The hull: the shell of the largest area; the wings: the two largest shells whose centroids
  // lie farthest out along the wingspan (the box's longest horizontal axis across the hull).
  std::vector<double> area(static_cast<std::size_t>(g.num_pieces), 0);
  std::vector<Eigen::Vector3d> c(static_cast<std::size_t>(g.num_pieces), Eigen::Vector3d::Zero());
  for (int f = 0; f < m.num_faces(); ++f) {
    area[static_cast<std::size_t>(g.piece[static_cast<std::size_t>(f)])] += g.area[static_cast<std::size_t>(f)];
    c[static_cast<std::size_t>(g.piece[static_cast<std::size_t>(f)])] +=
        g.area[static_cast<std::size_t>(f)] * g.centroid.row(f).transpose().cast<double>();
  }
  const int hull = static_cast<int>(std::max_element(area.begin(), area.end()) - area.begin());
  std::vector<int> seg_of_piece(static_cast<std::size_t>(g.num_pieces), -1);
  for (int f = 0; f < m.num_faces(); ++f) seg_of_piece[static_cast<std::size_t>(g.piece[static_cast<std::size_t>(f)])] = seg[static_cast<std::size_t>(f)];
  const double total = std::accumulate(area.begin(), area.end(), 0.0);
  int apart = 0, large = 0;
  for (int p = 0; p < g.num_pieces; ++p) {
    if (p == hull || area[static_cast<std::size_t>(p)] < 0.03 * total) continue;
    ++large;
    apart += seg_of_piece[static_cast<std::size_t>(p)] != seg_of_piece[static_cast<std::size_t>(hull)];
  }
  EXPECT_GE(large, 2);
  EXPECT_EQ(apart, large) << "every shell of >= 3% of the area (wings, engines) is a segment apart from the hull";
}

// Real-data floor: over the spaceships pack (11 game assets of separate shells), the shells of
// >= 1% of a model's area split between segments. Measured 0 of 161 with shell parts (35 of 161
// without: eval segmentation on the pack, 2026-12-22); a change that splits shells again fails.
TEST(ShellParts, SpaceshipsPackShellsStayWhole) {
  const auto assets = test::shared_data_dir("assets", "assets-cc0.tar.zst");
  if (!assets) GTEST_SKIP() << "game assets absent";
  int shells = 0;
  double split = 0;
  for (const auto& e : std::filesystem::directory_iterator(*assets / "spaceships_pack")) {
    if (e.path().extension() != ".glb") continue;
    Mesh m = load_mesh(e.path()).mesh;
    normalize_to_unit_cube(m);
    SampleSet samples = sample_surface(m, {});
    compute_shape_diameter(m, samples, {});
    const SegmentationResult r = segment_mesh(m, samples, {});
    int n = 0;
    split += split_shell_share(build_face_graph(m), r.face_segment, 0.01, &n) * n;
    shells += n;
  }
  ASSERT_GT(shells, 100);
  EXPECT_LE(split / shells, 0.05) << split << " of " << shells;
}
