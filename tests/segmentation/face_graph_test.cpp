// Dual graph, pieces and consistent orientation of triangle soups.
#include "segmentation/face_graph.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "synth/primitives.h"

namespace inspire {
namespace {

TEST(FaceGraph, ClosedBoxIsOnePieceWithThreeNeighboursPerFace) {
  const Mesh box = synth::make_box(Vec3(1, 1, 1), 10.0f);  // 12 triangles
  const FaceGraph g = build_face_graph(box);
  EXPECT_EQ(g.num_faces, 12);
  EXPECT_EQ(g.num_pieces, 1);
  EXPECT_EQ(g.edges.size(), 18u);
  for (int f = 0; f < 12; ++f) EXPECT_EQ(g.offset[static_cast<std::size_t>(f) + 1] - g.offset[static_cast<std::size_t>(f)], 3);
  // Box edges are convex 90-degree folds, diagonals flat.
  int folds = 0;
  for (const auto& e : g.edges) {
    if (e.cos_angle < 0.5f) {
      ++folds;
      EXPECT_FALSE(e.concave);
    }
  }
  EXPECT_EQ(folds, 12);
  EXPECT_TRUE(g.degenerate_free);
}

TEST(FaceGraph, FlippedFacesAreReorientedOutward) {
  Mesh box = synth::make_box(Vec3(1, 1, 1), 0.5f);
  const FaceGraph ref = build_face_graph(box);
  for (int f = 0; f < box.num_faces(); f += 3) std::swap(box.F(f, 1), box.F(f, 2));  // a soup with flipped faces
  const FaceGraph g = build_face_graph(box);
  for (int f = 0; f < box.num_faces(); ++f) {
    const Vec3 out = g.normal.row(f) * static_cast<float>(g.orientation[static_cast<std::size_t>(f)]);
    const Vec3 want = ref.normal.row(f) * static_cast<float>(ref.orientation[static_cast<std::size_t>(f)]);
    EXPECT_GT(out.dot(want), 0.99f) << f;
    // Outward: the normal points away from the box centre.
    EXPECT_GT(out.dot(g.centroid.row(f).transpose()), 0.0f) << f;
  }
}

TEST(FaceGraph, PiecesWeldingDuplicatesAndDegenerateFaces) {
  Mesh a = synth::make_box(Vec3(1, 1, 1), 10.0f);
  Mesh b = synth::transformed(a, synth::Affine::translation(Vec3(3, 0, 0)));
  synth::append(a, b);
  const int nf = a.num_faces();
  // Duplicate face 0 with its own copies of the vertices (unwelded in the file), and add a
  // zero-area face.
  const int nv = a.num_vertices();
  a.V.conservativeResize(nv + 3, 3);
  for (int k = 0; k < 3; ++k) a.V.row(nv + k) = a.V.row(a.F(0, k));
  a.F.conservativeResize(nf + 2, 3);
  a.F.row(nf) << nv, nv + 1, nv + 2;
  a.F.row(nf + 1) << 0, 0, 1;
  const FaceGraph g = build_face_graph(a);
  EXPECT_EQ(g.num_pieces, 2);
  EXPECT_EQ(g.piece[static_cast<std::size_t>(nf)], g.piece[0]);  // welded to the first box
  EXPECT_NE(g.piece[0], g.piece[static_cast<std::size_t>(nf - 1)]);
  EXPECT_FALSE(g.degenerate_free);
  EXPECT_EQ(g.area[static_cast<std::size_t>(nf + 1)], 0.0f);
  bool dup_adjacent = false;
  for (const auto& e : g.edges) dup_adjacent = dup_adjacent || (e.f == 0 && e.g == nf);
  EXPECT_TRUE(dup_adjacent);
  // Label components follow the dual graph.
  std::vector<int> labels(static_cast<std::size_t>(g.num_faces), 0);
  int count = 0;
  face_label_components(g, labels, &count);
  EXPECT_EQ(count, 2);
}

TEST(FaceGraph, BadVertexIndexThrows) {
  Mesh m = synth::make_box(Vec3(1, 1, 1), 10.0f);
  m.F(3, 1) = -1;
  EXPECT_THROW(build_face_graph(m), InputError);
  EXPECT_EQ(build_face_graph(Mesh()).num_faces, 0);
}

}  // namespace
}  // namespace inspire
