// The whole segmentation pipeline on tiny meshes built in code with known parts, and on bad
// input (each must segment without crashing, in bounded time: the work is capped by the
// sample count, so a test that hangs fails by the test runner's timeout).
#include "segmentation/segment_mesh.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>

#include "core/error.h"
#include "descriptors/shape_diameter.h"
#include "geometry/normalize.h"
#include "sampling/sample_surface.h"
#include "synth/primitives.h"
#include "test_util.h"

namespace inspire {
namespace {

using synth::Affine;

// Samples with SDF as indexing computes them (unit-cube mesh, 3000 samples by default).
SampleSet analyzed(const Mesh& mesh, int n = 3000, std::uint64_t seed = 7) {
  SampleSurfaceOptions so;
  so.count = n;
  so.seed = seed;
  SampleSet s = sample_surface(mesh, so);
  if (s.size() > 0) {
    ShapeDiameterOptions sd;
    sd.parallel = false;
    compute_shape_diameter(mesh, s, sd);
  }
  return s;
}

// 1 - Rand index over pairs of faces (O(F^2) is fine for these meshes: a few thousand faces).
double rand_index_error(const std::vector<int>& a, const std::vector<int>& b) {
  std::map<std::pair<int, int>, double> nij;
  std::map<int, double> na, nb;
  for (std::size_t f = 0; f < a.size(); ++f) {
    ++nij[{a[f], b[f]}];
    ++na[a[f]];
    ++nb[b[f]];
  }
  auto c2 = [](double n) { return 0.5 * n * (n - 1); };
  double sa = 0, sb = 0, sab = 0;
  for (const auto& [k, c] : na) sa += c2(c);
  for (const auto& [k, c] : nb) sb += c2(c);
  for (const auto& [k, c] : nij) sab += c2(c);
  return (sa + sb - 2 * sab) / c2(static_cast<double>(a.size()));
}

Mesh moved(const Mesh& m, const Vec3& t) { return synth::transformed(m, Affine::translation(t)); }

// Two boxes joined by a thin bar along x, symmetric about x = 0.
Mesh dumbbell() {
  Mesh m = moved(synth::make_box(Vec3(1, 1, 1), 0.1f), Vec3(-1.25f, 0, 0));
  synth::append(m, moved(synth::make_box(Vec3(1, 1, 1), 0.1f), Vec3(1.25f, 0, 0)));
  synth::append(m, synth::make_box(Vec3(1.6f, 0.16f, 0.16f), 0.05f));
  normalize_to_unit_cube(m);
  return m;
}

// Share of faces of each ground-truth part whose majority segment is its own (and not shared
// with another part): 1 when every part is exactly one segment.
double part_purity(const std::vector<int>& seg, const std::vector<int>& part) {
  std::map<int, std::map<int, int>> count;
  for (std::size_t f = 0; f < seg.size(); ++f) ++count[part[f]][seg[f]];
  int good = 0;
  for (const auto& [p, m] : count) {
    int best = 0;
    for (const auto& [s, c] : m) best = std::max(best, c);
    good += best;
  }
  return static_cast<double>(good) / static_cast<double>(seg.size());
}

void expect_valid(const SegmentationResult& r, const Mesh& mesh, const SampleSet& s) {
  ASSERT_EQ(static_cast<int>(r.face_segment.size()), mesh.num_faces());
  ASSERT_EQ(static_cast<int>(r.sample_segment.size()), s.size());
  ASSERT_EQ(static_cast<int>(r.segments.size()), r.num_segments);
  if (mesh.num_faces() > 0) {
    EXPECT_GE(r.num_segments, 1);
  }
  std::vector<int> faces(static_cast<std::size_t>(r.num_segments), 0);
  for (int l : r.face_segment) {
    ASSERT_GE(l, 0);
    ASSERT_LT(l, r.num_segments);
    ++faces[static_cast<std::size_t>(l)];
  }
  int total = 0;
  for (int g = 0; g < r.num_segments; ++g) {
    EXPECT_GT(faces[static_cast<std::size_t>(g)], 0) << "segment " << g << " has no face";
    EXPECT_EQ(r.segments[static_cast<std::size_t>(g)].faces, faces[static_cast<std::size_t>(g)]);
    EXPECT_TRUE(std::isfinite(r.segments[static_cast<std::size_t>(g)].area));
    total += r.segments[static_cast<std::size_t>(g)].faces;
  }
  EXPECT_EQ(total, mesh.num_faces());
  for (int i = 0; i < s.size(); ++i)
    EXPECT_EQ(r.sample_segment[static_cast<std::size_t>(i)], r.face_segment[static_cast<std::size_t>(s.face[static_cast<std::size_t>(i)])]);
}

TEST(SegmentMesh, TwoBoxesJoinedByAThinBarGiveThreeSegments) {
  const Mesh m = dumbbell();
  // Ground truth: the part each face came from (boxes 0 and 1, bar 2).
  std::vector<int> part(static_cast<std::size_t>(m.num_faces()));
  for (int f = 0; f < m.num_faces(); ++f) part[static_cast<std::size_t>(f)] = m.face_node[static_cast<std::size_t>(f)];
  const SampleSet s = analyzed(m);
  const SegmentationResult r = segment_mesh(m, s);
  expect_valid(r, m, s);
  EXPECT_EQ(r.num_segments, 3);
  EXPECT_GT(part_purity(r.face_segment, part), 0.97);
  EXPECT_LT(rand_index_error(r.face_segment, part), 0.03);
  EXPECT_TRUE(r.symmetry.found);
}

TEST(SegmentMesh, MirroredShapeGivesMirroredSegments) {
  // A body with two arms, a leg and a head, mirror-symmetric about x = 0 (in original units).
  Mesh half = moved(synth::make_cylinder(0.12f, 1.0f, 24), Vec3(0, 0, 0));
  half = synth::transformed(half, Affine::translation(Vec3(0.75f, 0.3f, 0)) * Affine::rotation(Vec3(0, 0, 1), 1.5708f));
  Mesh leg = moved(synth::make_cylinder(0.12f, 0.9f, 24), Vec3(0.25f, -0.95f, 0));
  Mesh m = synth::make_box(Vec3(0.8f, 1.0f, 0.5f), 0.08f);
  synth::append(m, half);
  synth::append(m, synth::mirrored_x(half));
  synth::append(m, leg);
  synth::append(m, synth::mirrored_x(leg));
  // Move it off-centre and scale: the plane is found wherever it is.
  m = synth::transformed(m, Affine::translation(Vec3(3, -2, 5)) * Affine::scaling(7.0f));
  const SampleSet s = analyzed(m);
  // The SDF method's own symmetry: the two arms overlap and weld into one shell, which shell
  // parts (segmentation/shell_parts.h) would keep whole.
  SegmentationOptions so;
  so.shells.enabled = false;
  const SegmentationResult r = segment_mesh(m, s, so);
  expect_valid(r, m, s);
  ASSERT_TRUE(r.symmetry.found);
  EXPECT_GT(std::abs(r.symmetry.normal.x()), 0.99f);
  // The plane in the caller's units: x = 3.
  EXPECT_NEAR(r.symmetry.offset / r.symmetry.normal.x(), 3.0f, 0.1f);
  EXPECT_GE(r.num_segments, 3);
  // Faces of the mirrored parts: the segment of a face and of its mirror image correspond one
  // to one (the left arm's segment mirrors the right arm's).
  std::map<std::pair<int, int>, int> pairs;
  std::map<int, std::set<int>> right_to_left;
  int n = 0;
  const std::vector<int> mirrored_nodes = {1, 2, 3, 4};  // right arm, left arm, right leg, left leg
  // Face f of node 1 has its mirror image at the same index within node 2 (mirrored_x keeps the
  // order), and likewise for nodes 3 and 4.
  auto first_face = [&](int node) {
    for (int f = 0; f < m.num_faces(); ++f)
      if (m.face_node[static_cast<std::size_t>(f)] == node) return f;
    return -1;
  };
  for (int pr = 0; pr < 2; ++pr) {
    const int a0 = first_face(mirrored_nodes[static_cast<std::size_t>(2 * pr)]);
    const int b0 = first_face(mirrored_nodes[static_cast<std::size_t>(2 * pr + 1)]);
    ASSERT_GE(a0, 0);
    ASSERT_GE(b0, 0);
    for (int k = 0; a0 + k < m.num_faces() && m.face_node[static_cast<std::size_t>(a0 + k)] == mirrored_nodes[static_cast<std::size_t>(2 * pr)]; ++k) {
      const int la = r.face_segment[static_cast<std::size_t>(a0 + k)], lb = r.face_segment[static_cast<std::size_t>(b0 + k)];
      ++pairs[{la, lb}];
      right_to_left[la].insert(lb);
      ++n;
    }
  }
  ASSERT_GT(n, 0);
  // At most a few boundary faces break the correspondence (measured 0.99; 0.94 without the
  // symmetric face vote, 0.90 without symmetry).
  int dominant = 0;
  std::map<int, int> best_for;
  for (const auto& [k, c] : pairs) best_for[k.first] = std::max(best_for[k.first], c);
  for (const auto& [a, c] : best_for) dominant += c;
  EXPECT_GT(static_cast<double>(dominant) / n, 0.97);

  // The arms are segments of their own, not one segment with the body: a right-arm segment is
  // not the left-arm segment.
  const int ra = r.face_segment[static_cast<std::size_t>(first_face(1))];
  const int la = r.face_segment[static_cast<std::size_t>(first_face(2))];
  const int body = r.face_segment[0];
  EXPECT_NE(ra, la);
  EXPECT_NE(ra, body);
}

TEST(SegmentMesh, SameSeedSameSegmentation) {
  const Mesh m = dumbbell();
  const SampleSet s = analyzed(m);
  const SegmentationResult a = segment_mesh(m, s), b = segment_mesh(m, s);
  EXPECT_EQ(a.face_segment, b.face_segment);
}

TEST(SegmentMesh, HugeAndTinyCoordinatesSegmentLikeTheUnitCube) {
  const Mesh m = dumbbell();
  const SampleSet s = analyzed(m);
  const SegmentationResult ref = segment_mesh(m, s);
  for (float scale : {1e-7f, 1e7f}) {
    for (const Vec3& shift : {Vec3(0, 0, 0), Vec3(3, -1, 2)}) {
      Mesh big = m;
      SampleSet sb = s;
      for (int v = 0; v < big.num_vertices(); ++v) big.V.row(v) = (big.V.row(v).transpose() + shift) * scale;
      for (int i = 0; i < sb.size(); ++i) sb.P.row(i) = (sb.P.row(i).transpose() + shift) * scale;
      const SegmentationResult r = segment_mesh(big, sb);
      expect_valid(r, big, sb);
      EXPECT_EQ(r.num_segments, ref.num_segments) << "scale " << scale;
      EXPECT_LT(rand_index_error(r.face_segment, ref.face_segment), 0.02) << "scale " << scale;
      for (const auto& st : r.segments) EXPECT_TRUE(std::isfinite(st.centroid.x()));
    }
  }
}

TEST(SegmentMesh, SingleFace) {
  Mesh m;
  m.V.resize(3, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  m.F.resize(1, 3);
  m.F << 0, 1, 2;
  const SampleSet s = analyzed(m, 50);
  const SegmentationResult r = segment_mesh(m, s);
  expect_valid(r, m, s);
  EXPECT_EQ(r.num_segments, 1);
}

TEST(SegmentMesh, EmptyMeshAndNoSamples) {
  const SegmentationResult empty = segment_mesh(Mesh(), SampleSet());
  EXPECT_EQ(empty.num_segments, 0);
  EXPECT_TRUE(empty.face_segment.empty());
  const Mesh m = dumbbell();
  const SegmentationResult r = segment_mesh(m, SampleSet());
  expect_valid(r, m, SampleSet());
  EXPECT_EQ(r.num_segments, 1);
}

TEST(SegmentMesh, ThousandsOfDisconnectedPieces) {
  // 3000 tiny scattered tetrahedra-like triangle pairs (a soup of specks) plus one box.
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Mesh m = synth::make_box(Vec3(0.3f, 0.3f, 0.3f), 0.05f);
  const int pieces = 3000;
  const int v0 = m.num_vertices(), f0 = m.num_faces();
  m.V.conservativeResize(v0 + 3 * pieces, 3);
  m.F.conservativeResize(f0 + pieces, 3);
  for (int p = 0; p < pieces; ++p) {
    const Vec3 c(u(rng), u(rng), u(rng));
    for (int k = 0; k < 3; ++k) m.V.row(v0 + 3 * p + k) = c + 0.01f * Vec3(u(rng), u(rng), u(rng));
    m.F.row(f0 + p) << v0 + 3 * p, v0 + 3 * p + 1, v0 + 3 * p + 2;
  }
  m.face_node.assign(static_cast<std::size_t>(m.num_faces()), 0);
  const SampleSet s = analyzed(m);
  const SegmentationResult r = segment_mesh(m, s);
  expect_valid(r, m, s);
  EXPECT_LE(r.num_segments, 200);  // specks join segments, they are not one segment each
}

TEST(SegmentMesh, ZeroAreaAndDuplicatedFaces) {
  Mesh m = dumbbell();
  const int f0 = m.num_faces(), v0 = m.num_vertices();
  // Every face duplicated (same vertices), plus zero-area faces: repeated vertex, collinear.
  m.F.conservativeResize(2 * f0 + 2, 3);
  for (int f = 0; f < f0; ++f) m.F.row(f0 + f) = m.F.row(f);
  m.V.conservativeResize(v0 + 3, 3);
  m.V.row(v0) = Vec3(0.5f, 0.5f, 0.5f);
  m.V.row(v0 + 1) = Vec3(0.6f, 0.5f, 0.5f);
  m.V.row(v0 + 2) = Vec3(0.7f, 0.5f, 0.5f);
  m.F.row(2 * f0) << v0, v0, v0 + 1;
  m.F.row(2 * f0 + 1) << v0, v0 + 1, v0 + 2;
  m.face_node.resize(static_cast<std::size_t>(m.num_faces()), 0);
  const SampleSet s = analyzed(m);
  const SegmentationResult r = segment_mesh(m, s);
  expect_valid(r, m, s);
  EXPECT_GE(r.num_segments, 2);
  // A duplicated face lies where its original lies: they get the same segment.
  int same = 0;
  for (int f = 0; f < f0; ++f) same += r.face_segment[static_cast<std::size_t>(f)] == r.face_segment[static_cast<std::size_t>(f0 + f)];
  EXPECT_GT(same, 0.97 * f0);
}

TEST(SegmentMesh, NoSymmetry) {
  // An asymmetric shape: an L of two boxes offset in z, and a tilted spike.
  Mesh m = synth::make_box(Vec3(1.0f, 0.3f, 0.3f), 0.05f);
  synth::append(m, moved(synth::make_box(Vec3(0.3f, 0.7f, 0.5f), 0.05f), Vec3(0.35f, 0.5f, 0.15f)));
  synth::append(m, synth::transformed(synth::make_cylinder(0.06f, 0.8f, 16),
                                      Affine::translation(Vec3(-0.3f, 0.5f, -0.1f)) * Affine::rotation(Vec3(1, 0, 1), 0.6f)));
  normalize_to_unit_cube(m);
  const SampleSet s = analyzed(m);
  const SegmentationResult r = segment_mesh(m, s);
  expect_valid(r, m, s);
  EXPECT_FALSE(r.symmetry.found);
  EXPECT_GE(r.num_segments, 2);
  SegmentationOptions o;
  o.use_symmetry = false;
  const SegmentationResult r2 = segment_mesh(m, s, o);
  expect_valid(r2, m, s);
}

TEST(SegmentMesh, FewSamplesAndNoSdf) {
  const Mesh m = dumbbell();
  for (int n : {1, 2, 5, 30}) {
    SampleSet s = analyzed(m, n);
    const SegmentationResult r = segment_mesh(m, s);
    expect_valid(r, m, s);
    s.sdf.clear();
    const SegmentationResult r2 = segment_mesh(m, s);
    expect_valid(r2, m, s);
  }
}

TEST(SegmentMesh, BadInputThrowsInputError) {
  const Mesh m = dumbbell();
  const SampleSet good = analyzed(m, 200);
  SampleSet s = good;
  s.face[3] = m.num_faces();
  EXPECT_THROW(segment_mesh(m, s), InputError);
  s = good;
  s.sdf.pop_back();
  EXPECT_THROW(segment_mesh(m, s), InputError);
  s = good;
  s.P(0, 1) = std::nanf("");
  EXPECT_THROW(segment_mesh(m, s), InputError);
  Mesh bad = m;
  bad.F(0, 0) = bad.num_vertices();
  EXPECT_THROW(segment_mesh(bad, good), InputError);
  bad = m;
  bad.V(0, 0) = std::numeric_limits<float>::infinity();
  EXPECT_THROW(segment_mesh(bad, good), InputError);
  // A NaN SDF value is not an error: it counts as 0.
  s = good;
  s.sdf[5] = std::nanf("");
  EXPECT_NO_THROW(segment_mesh(m, s));
}

}  // namespace
}  // namespace inspire
