// Carrying sample labels to faces: majority vote, regularization, unreached pieces, slivers.
#include "segmentation/face_transfer.h"

#include <gtest/gtest.h>

#include "sampling/sample_surface.h"
#include "synth/primitives.h"

namespace inspire {
namespace {

SampleSet sampled(const Mesh& m, int n, std::uint64_t seed = 9) {
  SampleSurfaceOptions so;
  so.count = n;
  so.seed = seed;
  return sample_surface(m, so);
}

TEST(FaceTransfer, FacesTakeTheLabelOfTheSamplesAroundThem) {
  const Mesh m = synth::make_box(Vec3(2, 1, 1), 0.05f);
  const SampleSet s = sampled(m, 3000);
  std::vector<int> labels(static_cast<std::size_t>(s.size()));
  for (int i = 0; i < s.size(); ++i) labels[static_cast<std::size_t>(i)] = s.P(i, 0) < 0 ? 0 : 1;
  const FaceGraph g = build_face_graph(m);
  const FaceTransferResult r = transfer_labels_to_faces(m, g, s, labels, 2);
  ASSERT_EQ(static_cast<int>(r.face_label.size()), m.num_faces());
  int wrong = 0, far = 0;
  for (int f = 0; f < m.num_faces(); ++f) {
    const float x = g.centroid(f, 0);
    if (std::abs(x) < 0.1f) continue;  // the boundary band may go either way
    ++far;
    wrong += r.face_label[static_cast<std::size_t>(f)] != (x < 0 ? 0 : 1);
  }
  EXPECT_EQ(wrong, 0) << "of " << far;
  EXPECT_EQ(r.unreached_faces, 0);
}

TEST(FaceTransfer, RegularizationRemovesNoiseAndSlivers) {
  const Mesh m = synth::make_box(Vec3(2, 1, 1), 0.05f);
  const SampleSet s = sampled(m, 3000);
  std::vector<int> labels(static_cast<std::size_t>(s.size()));
  for (int i = 0; i < s.size(); ++i) labels[static_cast<std::size_t>(i)] = s.P(i, 0) < 0 ? 0 : 1;
  // A speck of a third label: the samples within 0.12 of a point on the y = 0.5 face (about
  // 0.5% of the area).
  for (int i = 0; i < s.size(); ++i)
    if ((s.P.row(i).transpose() - Vec3(0.5f, 0.5f, 0.0f)).norm() < 0.12f) labels[static_cast<std::size_t>(i)] = 2;
  const FaceGraph g = build_face_graph(m);
  FaceTransferOptions clean;
  clean.min_region_area = 0.01f;
  const FaceTransferResult r = transfer_labels_to_faces(m, g, s, labels, 3, clean);
  int third = 0;
  for (int l : r.face_label) third += l == 2;
  EXPECT_EQ(third, 0);
  FaceTransferOptions raw;
  raw.regularize = false;
  raw.min_region_area = 0;
  const FaceTransferResult n = transfer_labels_to_faces(m, g, s, labels, 3, raw);
  int third_raw = 0;
  for (int l : n.face_label) third_raw += l == 2;
  EXPECT_GT(third_raw, 0);  // without the regularization and the sliver pass the speck shows
}

TEST(FaceTransfer, PiecesWithoutSamplesStillGetOneLabel) {
  // A big box sampled, and a far tiny box no sample lies on.
  Mesh m = synth::make_box(Vec3(1, 1, 1), 0.1f);
  const int f0 = m.num_faces();
  const SampleSet s = sampled(m, 500);
  synth::append(m, synth::transformed(synth::make_box(Vec3(0.05f, 0.05f, 0.05f), 0.01f), synth::Affine::translation(Vec3(0.9f, 0, 0))));
  std::vector<int> labels(static_cast<std::size_t>(s.size()));
  for (int i = 0; i < s.size(); ++i) labels[static_cast<std::size_t>(i)] = s.P(i, 1) < 0 ? 0 : 1;
  const FaceGraph g = build_face_graph(m);
  FaceTransferOptions o;
  o.min_region_area = 0;
  const FaceTransferResult r = transfer_labels_to_faces(m, g, s, labels, 2, o);
  EXPECT_EQ(r.unreached_faces, m.num_faces() - f0);
  for (int f = f0; f < m.num_faces(); ++f) EXPECT_EQ(r.face_label[static_cast<std::size_t>(f)], r.face_label[static_cast<std::size_t>(f0)]);
}

TEST(FaceTransfer, MirrorVoteMakesMirrorFacesAgree) {
  // Samples labelled by a boundary that is not symmetric (x < 0.13): with a mirror vote about
  // x = 0 mapping label 0 <-> 1 the face labels become mirror images.
  const Mesh m = synth::make_box(Vec3(2, 1, 1), 0.05f);
  const SampleSet s = sampled(m, 3000);
  std::vector<int> labels(static_cast<std::size_t>(s.size()));
  for (int i = 0; i < s.size(); ++i) labels[static_cast<std::size_t>(i)] = s.P(i, 0) < 0.13f ? 0 : 1;
  const FaceGraph g = build_face_graph(m);
  FaceVoteMirror mirror;
  mirror.normal = Vec3::UnitX();
  mirror.offset = 0;
  mirror.label_map = {1, 0};
  mirror.max_dist = 0.1f;
  FaceTransferOptions o;
  o.regularize = false;
  const FaceTransferResult plain = transfer_labels_to_faces(m, g, s, labels, 2, o);
  const FaceTransferResult sym = transfer_labels_to_faces(m, g, s, labels, 2, o, &mirror);
  auto zero_share_right = [&](const std::vector<int>& fl) {
    int n = 0, z = 0;
    for (int f = 0; f < m.num_faces(); ++f)
      if (g.centroid(f, 0) > 0.02f && g.centroid(f, 0) < 0.12f) {
        ++n;
        z += fl[static_cast<std::size_t>(f)] == 0;
      }
    return static_cast<double>(z) / std::max(1, n);
  };
  EXPECT_GT(zero_share_right(plain.face_label), 0.9);  // the sample boundary at 0.13
  EXPECT_LT(zero_share_right(sym.face_label), 0.6);    // votes from the mirror side pull it to 0
}

TEST(FaceTransfer, EmptyInputs) {
  const Mesh m = synth::make_box(Vec3(1, 1, 1), 0.5f);
  const FaceGraph g = build_face_graph(m);
  const FaceTransferResult r = transfer_labels_to_faces(m, g, SampleSet(), {}, 3);
  ASSERT_EQ(static_cast<int>(r.face_label.size()), m.num_faces());
  for (int l : r.face_label) EXPECT_EQ(l, 0);
  std::vector<int> labels(static_cast<std::size_t>(g.num_faces), 0);
  EXPECT_EQ(remove_slivers(g, labels, 0.0f), 0);
}

}  // namespace
}  // namespace inspire
