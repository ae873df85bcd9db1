// Global reflective symmetry: detection, mirror partners, mirror-consistent labels.
#include "segmentation/symmetry.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "sampling/sample_surface.h"
#include "synth/primitives.h"

namespace inspire {
namespace {

using synth::Affine;

SampleSet sampled(const Mesh& m, int n = 2000) {
  SampleSurfaceOptions so;
  so.count = n;
  so.seed = 5;
  return sample_surface(m, so);
}

// A symmetric shape about x = 0.5 (unit-cube-ish coordinates): a body with two side blocks.
Mesh symmetric_shape() {
  Mesh m = synth::transformed(synth::make_box(Vec3(0.3f, 0.6f, 0.3f), 0.05f), Affine::translation(Vec3(0.5f, 0.5f, 0.5f)));
  const Mesh side = synth::make_box(Vec3(0.2f, 0.1f, 0.1f), 0.03f);
  synth::append(m, synth::transformed(side, Affine::translation(Vec3(0.75f, 0.7f, 0.5f))));
  synth::append(m, synth::transformed(side, Affine::translation(Vec3(0.25f, 0.7f, 0.5f))));
  return m;
}

TEST(Symmetry, FindsThePlaneOfASymmetricShapeEvenWhenTilted) {
  const SampleSet s = sampled(symmetric_shape());
  const SymmetryPlane p = detect_symmetry(s);
  ASSERT_TRUE(p.found);
  EXPECT_GT(p.score, 0.9f);
  // Either the x plane (the designed one) or another true plane of the boxes (z = 0.5).
  const bool x_plane = std::abs(p.normal.x()) > 0.99f && std::abs(p.signed_distance(Vec3(0.5f, 0.3f, 0.2f))) < 0.01f;
  const bool z_plane = std::abs(p.normal.z()) > 0.99f && std::abs(p.signed_distance(Vec3(0.1f, 0.3f, 0.5f))) < 0.01f;
  EXPECT_TRUE(x_plane || z_plane);
  // Rotated by 20 degrees about z and moved: the plane follows.
  const Affine t = Affine::translation(Vec3(0.1f, -0.05f, 0)) * Affine::rotation(Vec3(0, 0, 1), 0.35f);
  const SampleSet r = sampled(synth::transformed(symmetric_shape(), t));
  const SymmetryPlane q = detect_symmetry(r);
  ASSERT_TRUE(q.found);
  // Reflecting every sample lands near another sample.
  int close = 0;
  for (int i = 0; i < r.size(); ++i) {
    const Vec3 m = q.reflect(r.P.row(i).transpose());
    float best = 1e9f;
    for (int j = 0; j < r.size(); j += 1) best = std::min(best, (r.P.row(j).transpose() - m).squaredNorm());
    close += best < 0.03f * 0.03f;
  }
  EXPECT_GT(close, 0.9 * r.size());
}

// Refinement stops once the plane no longer moves: the same plane as running every iteration.
TEST(Symmetry, ConvergedRefinementGivesThePlaneOfFullRefinement) {
  const Affine t = Affine::translation(Vec3(0.1f, -0.05f, 0)) * Affine::rotation(Vec3(0, 0, 1), 0.35f);
  const SampleSet r = sampled(synth::transformed(symmetric_shape(), t));
  SymmetryOptions full;
  full.converged = 0;  // never stops early
  const SymmetryPlane a = detect_symmetry(r), b = detect_symmetry(r, full);
  ASSERT_TRUE(a.found);
  ASSERT_TRUE(b.found);
  EXPECT_GT(std::abs(a.normal.dot(b.normal)), 0.999f);
  EXPECT_NEAR(a.score, b.score, 0.02f);
  const Vec3 x = r.P.colwise().mean().transpose();
  EXPECT_NEAR(std::abs(a.signed_distance(x)), std::abs(b.signed_distance(x)), 0.01f);
}

TEST(Symmetry, AsymmetricShapeHasNoPlane) {
  Mesh m = synth::make_box(Vec3(0.6f, 0.15f, 0.15f), 0.03f);
  synth::append(m, synth::transformed(synth::make_box(Vec3(0.15f, 0.5f, 0.3f), 0.03f), Affine::translation(Vec3(0.2f, 0.3f, 0.1f))));
  synth::append(m, synth::transformed(synth::make_cylinder(0.04f, 0.5f, 12),
                                      Affine::translation(Vec3(-0.2f, 0.2f, -0.1f)) * Affine::rotation(Vec3(1, 0, 1), 0.7f)));
  const SymmetryPlane p = detect_symmetry(sampled(m));
  EXPECT_FALSE(p.found);
  EXPECT_LT(p.score, SymmetryOptions{}.min_score);
  EXPECT_FALSE(detect_symmetry(SampleSet()).found);
}

TEST(Symmetry, MirrorPartnersAndSymmetrizedLabels) {
  const SampleSet s = sampled(symmetric_shape());
  SymmetryPlane p;
  p.found = true;
  p.normal = Vec3::UnitX();
  p.offset = 0.5f;
  const std::vector<int> partners = mirror_partners(s, p, 0.04f);
  int have = 0;
  for (int i = 0; i < s.size(); ++i) {
    const int q = partners[static_cast<std::size_t>(i)];
    if (q < 0) continue;
    ++have;
    EXPECT_LT((p.reflect(s.P.row(i).transpose()) - s.P.row(q).transpose()).norm(), 0.04f);
  }
  EXPECT_GT(have, 0.95 * s.size());
  // Labels: left block, body, right block, but the left block's labels are scrambled on half
  // its samples and the body is cut in two by the plane. Symmetrized: the two blocks are
  // mirror segments (distinct, same size), and the body is one segment, not cut by the plane.
  const SampleGraph g = build_sample_graph(s, SampleGraphOptions{10, 0.0f, true, 3});
  std::vector<int> labels(static_cast<std::size_t>(s.size()));
  for (int i = 0; i < s.size(); ++i) {
    const float x = s.P(i, 0);
    labels[static_cast<std::size_t>(i)] = x > 0.65f ? 2 : x < 0.35f ? (i % 2 ? 0 : 1) : x < 0.5f ? 3 : 1;
  }
  const std::vector<int> out = symmetrize_labels(s, g, labels, p, partners, 0.02f);
  auto label_at = [&](float xlo, float xhi) {
    std::map<int, int> c;
    for (int i = 0; i < s.size(); ++i)
      if (s.P(i, 0) > xlo && s.P(i, 0) < xhi) ++c[out[static_cast<std::size_t>(i)]];
    int best = -1, n = 0;
    for (const auto& [l, k] : c)
      if (k > n) {
        best = l;
        n = k;
      }
    return std::make_pair(best, c.size());
  };
  const auto [right, nr] = label_at(0.66f, 1.0f);
  const auto [left, nl] = label_at(0.0f, 0.34f);
  const auto [body, nb] = label_at(0.36f, 0.64f);
  EXPECT_NE(left, right);
  EXPECT_NE(body, right);
  EXPECT_EQ(nl, 1u);  // the scrambled side took its mirror's single label
  EXPECT_EQ(nb, 1u);  // the body is one segment across the plane
  (void)nr;
}

}  // namespace
}  // namespace inspire
