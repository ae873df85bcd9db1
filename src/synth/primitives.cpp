#include "synth/primitives.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <string>
#include <utility>

#include "core/error.h"

namespace inspire::synth {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;

void require_positive(float value, const char* primitive, const char* parameter) {
  if (!std::isfinite(value) || value <= 0.0f)
    throw InputError(std::string(primitive) + ": " + parameter + " must be a finite positive number, got " +
                     std::to_string(value));
}

// Growable vertex/face lists, converted to a Mesh at the end.
struct Soup {
  std::vector<Vec3> v;
  std::vector<Eigen::Vector3i> f;

  int add(const Vec3& p) {
    v.push_back(p);
    return static_cast<int>(v.size()) - 1;
  }
  // Quad a-b-c-d (in order around it) as two triangles, split along the shorter diagonal.
  void quad(int a, int b, int c, int d) {
    if ((v[a] - v[c]).squaredNorm() <= (v[b] - v[d]).squaredNorm()) {
      f.emplace_back(a, b, c);
      f.emplace_back(a, c, d);
    } else {
      f.emplace_back(a, b, d);
      f.emplace_back(b, c, d);
    }
  }
};

double soup_volume(const Soup& s) {
  double vol = 0.0;
  for (const auto& t : s.f) {
    const Eigen::Vector3d a = s.v[t[0]].cast<double>(), b = s.v[t[1]].cast<double>(),
                          c = s.v[t[2]].cast<double>();
    vol += a.dot(b.cross(c));
  }
  return vol / 6.0;
}

// Converts to a Mesh; when `fix_orientation`, reverses every face if the enclosed volume is
// negative (used by the swept constructions whose winding depends on the caller's input).
Mesh to_mesh(Soup& s, const char* name, bool fix_orientation) {
  if (fix_orientation && soup_volume(s) < 0.0)
    for (auto& t : s.f) std::swap(t[1], t[2]);
  Mesh m;
  m.V.resize(static_cast<Eigen::Index>(s.v.size()), 3);
  for (size_t i = 0; i < s.v.size(); ++i) m.V.row(static_cast<Eigen::Index>(i)) = s.v[i].transpose();
  m.F.resize(static_cast<Eigen::Index>(s.f.size()), 3);
  for (size_t i = 0; i < s.f.size(); ++i) m.F.row(static_cast<Eigen::Index>(i)) = s.f[i].transpose();
  m.face_node.assign(s.f.size(), 0);
  m.nodes = {name};
  return m;
}

// The workhorse: a surface through a sequence of rings (each M points), optionally closed by
// a pole before the first ring and after the last one, or wrapped (last ring joins the first).
Mesh ring_surface(const std::vector<std::vector<Vec3>>& rings, const Vec3* start_pole, const Vec3* end_pole,
                  bool wrap, const char* name) {
  Soup s;
  const int n = static_cast<int>(rings.size());
  const int m = static_cast<int>(rings.front().size());
  s.v.reserve(static_cast<size_t>(n * m + 2));
  for (const auto& r : rings)
    for (const auto& p : r) s.add(p);
  auto id = [m](int i, int j) { return i * m + (j % m); };
  const int strips = wrap ? n : n - 1;
  for (int i = 0; i < strips; ++i) {
    const int i1 = (i + 1) % n;
    for (int j = 0; j < m; ++j) s.quad(id(i, j), id(i, j + 1), id(i1, j + 1), id(i1, j));
  }
  if (start_pole) {
    const int p = s.add(*start_pole);
    for (int j = 0; j < m; ++j) s.f.emplace_back(p, id(0, j + 1), id(0, j));
  }
  if (end_pole) {
    const int p = s.add(*end_pole);
    for (int j = 0; j < m; ++j) s.f.emplace_back(id(n - 1, j), id(n - 1, j + 1), p);
  }
  return to_mesh(s, name, true);
}

Vec3 centroid(const std::vector<Vec3>& ring) {
  Vec3 c = Vec3::Zero();
  for (const auto& p : ring) c += p;
  return c / static_cast<float>(ring.size());
}

// Number of concentric rings for a flat cap so radial steps match the ring's edge length.
int cap_steps(const std::vector<Vec3>& ring, const Vec3& c) {
  double perimeter = 0.0, radius = 0.0;
  for (size_t j = 0; j < ring.size(); ++j) {
    perimeter += (ring[(j + 1) % ring.size()] - ring[j]).norm();
    radius += (ring[j] - c).norm();
  }
  radius /= static_cast<double>(ring.size());
  const double edge = perimeter / static_cast<double>(ring.size());
  if (edge <= 0.0) return 1;
  return std::clamp(static_cast<int>(std::lround(radius / edge)), 1, 24);
}

// Inner rings of a flat cap, from the outer ring inward (excluding the ring and the centre).
std::vector<std::vector<Vec3>> flat_cap_rings(const std::vector<Vec3>& ring, const Vec3& c, int steps) {
  std::vector<std::vector<Vec3>> out;
  for (int k = 1; k < steps; ++k) {
    const float s = 1.0f - static_cast<float>(k) / static_cast<float>(steps);
    std::vector<Vec3> r;
    r.reserve(ring.size());
    for (const auto& p : ring) r.push_back(c + s * (p - c));
    out.push_back(std::move(r));
  }
  return out;
}

// Assembles [start cap rings (inner to outer)] + body + [end cap rings (outer to inner)] with
// poles at the cap centres. start_cap/end_cap are ordered outer to inner.
Mesh capped_rings(std::vector<std::vector<Vec3>> start_cap, const std::vector<std::vector<Vec3>>& body,
                  const std::vector<std::vector<Vec3>>& end_cap, const Vec3& start_pole, const Vec3& end_pole,
                  const char* name) {
  std::vector<std::vector<Vec3>> all;
  all.reserve(start_cap.size() + body.size() + end_cap.size());
  std::reverse(start_cap.begin(), start_cap.end());
  for (auto& r : start_cap) all.push_back(std::move(r));
  for (const auto& r : body) all.push_back(r);
  for (const auto& r : end_cap) all.push_back(r);
  return ring_surface(all, &start_pole, &end_pole, false, name);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Affine maps and mesh utilities.

Affine Affine::operator*(const Affine& o) const {
  Affine r;
  r.L = L * o.L;
  r.t = L * o.t + t;
  return r;
}

Affine Affine::translation(const Vec3& t) {
  Affine a;
  a.t = t;
  return a;
}

Affine Affine::scaling(const Vec3& s) {
  Affine a;
  a.L = s.asDiagonal();
  return a;
}

Affine Affine::rotation(const Vec3& axis, float radians) {
  if (!(axis.norm() > 0.0f)) throw InputError("Affine::rotation: the rotation axis is zero");
  Affine a;
  a.L = Eigen::AngleAxisf(radians, axis.normalized()).toRotationMatrix();
  return a;
}

Mesh transformed(const Mesh& mesh, const Affine& a) {
  Mesh m = mesh;
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) m.V.row(i) = a.apply(mesh.V.row(i).transpose()).transpose();
  if (a.L.determinant() < 0.0f) m.F.col(1).swap(m.F.col(2));
  return m;
}

Mesh mirrored_x(const Mesh& mesh) { return transformed(mesh, Affine::scaling(Vec3(-1.0f, 1.0f, 1.0f))); }

void append(Mesh& dst, const Mesh& src) {
  const int nv = dst.num_vertices();
  const int nn = static_cast<int>(dst.nodes.size());
  MatX3f V(dst.V.rows() + src.V.rows(), 3);
  V.topRows(dst.V.rows()) = dst.V;
  V.bottomRows(src.V.rows()) = src.V;
  MatX3i F(dst.F.rows() + src.F.rows(), 3);
  F.topRows(dst.F.rows()) = dst.F;
  F.bottomRows(src.F.rows()) = (src.F.array() + nv).matrix();
  dst.V = std::move(V);
  dst.F = std::move(F);
  dst.face_node.resize(static_cast<size_t>(dst.F.rows() - src.F.rows()), 0);
  for (Eigen::Index f = 0; f < src.F.rows(); ++f)
    dst.face_node.push_back(nn + (src.face_node.empty() ? 0 : src.face_node[static_cast<size_t>(f)]));
  if (src.nodes.empty())
    dst.nodes.emplace_back("part");
  else
    dst.nodes.insert(dst.nodes.end(), src.nodes.begin(), src.nodes.end());
}

double signed_volume(const Mesh& mesh) {
  double vol = 0.0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)).transpose().cast<double>();
    const Eigen::Vector3d b = mesh.V.row(mesh.F(f, 1)).transpose().cast<double>();
    const Eigen::Vector3d c = mesh.V.row(mesh.F(f, 2)).transpose().cast<double>();
    vol += a.dot(b.cross(c));
  }
  return vol / 6.0;
}

double surface_area(const Mesh& mesh) {
  double area = 0.0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)).transpose().cast<double>();
    const Eigen::Vector3d b = mesh.V.row(mesh.F(f, 1)).transpose().cast<double>();
    const Eigen::Vector3d c = mesh.V.row(mesh.F(f, 2)).transpose().cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

bool is_closed_oriented(const Mesh& mesh) {
  std::vector<std::uint64_t> edges;
  edges.reserve(static_cast<size_t>(mesh.F.rows()) * 3);
  auto key = [](int a, int b) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
  };
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.F(f, k), b = mesh.F(f, (k + 1) % 3);
      if (a == b) return false;
      edges.push_back(key(a, b));
    }
  std::sort(edges.begin(), edges.end());
  if (std::adjacent_find(edges.begin(), edges.end()) != edges.end()) return false;  // non-manifold
  for (std::uint64_t e : edges) {
    const int a = static_cast<int>(e >> 32), b = static_cast<int>(e & 0xffffffffu);
    if (!std::binary_search(edges.begin(), edges.end(), key(b, a))) return false;  // open or flipped
  }
  return !edges.empty();
}

// ---------------------------------------------------------------------------------------------
// Lattice-based primitives: box and superellipsoid.

namespace {

// Outward-facing quads on the surface of an nx by ny by nz lattice of cells; `pos` maps a
// lattice point to space. Lattice points shared by faces are welded through integer keys.
template <typename Pos>
Mesh lattice_surface(const Eigen::Vector3i& n, Pos pos, const char* name) {
  Soup s;
  std::map<std::array<int, 3>, int> index;
  auto vertex = [&](std::array<int, 3> q) {
    auto it = index.find(q);
    if (it != index.end()) return it->second;
    const int id = s.add(pos(q));
    index.emplace(q, id);
    return id;
  };
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, w = (axis + 2) % 3;  // e_u x e_w = e_axis
    for (int side = 0; side < 2; ++side) {
      const int fixed = side ? n[axis] : 0;
      for (int i = 0; i < n[u]; ++i)
        for (int j = 0; j < n[w]; ++j) {
          std::array<int, 3> q00{}, q10{}, q11{}, q01{};
          q00[axis] = q10[axis] = q11[axis] = q01[axis] = fixed;
          q00[u] = i, q00[w] = j;
          q10[u] = i + 1, q10[w] = j;
          q11[u] = i + 1, q11[w] = j + 1;
          q01[u] = i, q01[w] = j + 1;
          const int a = vertex(q00), b = vertex(q10), c = vertex(q11), d = vertex(q01);
          if (side)
            s.quad(a, b, c, d);
          else
            s.quad(a, d, c, b);
        }
    }
  }
  return to_mesh(s, name, false);
}

}  // namespace

Mesh make_box(const Vec3& size, float max_edge) {
  require_positive(size.x(), "make_box", "size.x");
  require_positive(size.y(), "make_box", "size.y");
  require_positive(size.z(), "make_box", "size.z");
  require_positive(max_edge, "make_box", "max_edge");
  Eigen::Vector3i n;
  for (int k = 0; k < 3; ++k) n[k] = std::clamp(static_cast<int>(std::ceil(size[k] / max_edge - 1e-4f)), 1, 64);
  const Vec3 half = 0.5f * size;
  return lattice_surface(
      n,
      [&](const std::array<int, 3>& q) {
        Vec3 p;
        for (int k = 0; k < 3; ++k) p[k] = -half[k] + size[k] * static_cast<float>(q[k]) / static_cast<float>(n[k]);
        return p;
      },
      "box");
}

Mesh make_superellipsoid(const Vec3& half, float exponent, int segments) {
  for (int k = 0; k < 3; ++k) require_positive(half[k], "make_superellipsoid", "half extent");
  if (!std::isfinite(exponent)) throw InputError("make_superellipsoid: exponent must be finite");
  const float p = std::max(exponent, 1.2f);
  segments = std::clamp(segments, 2, 128);
  const float longest = half.maxCoeff();
  Eigen::Vector3i n;
  for (int k = 0; k < 3; ++k)
    n[k] = std::max(2, static_cast<int>(std::lround(static_cast<float>(segments) * half[k] / longest)));
  return lattice_surface(
      n,
      [&](const std::array<int, 3>& q) {
        Vec3 d;
        for (int k = 0; k < 3; ++k) {
          const float c = -1.0f + 2.0f * static_cast<float>(q[k]) / static_cast<float>(n[k]);
          d[k] = std::tan(c * kPi / 4.0f);  // equal-angle spacing on the unit sphere
        }
        float norm = 0.0f;
        for (int k = 0; k < 3; ++k) norm += std::pow(std::abs(d[k]), p);
        norm = std::pow(norm, 1.0f / p);
        return Vec3((d.array() / norm * half.array()).matrix());
      },
      "superellipsoid");
}

Mesh make_ellipsoid(const Vec3& radii, int subdiv) {
  for (int k = 0; k < 3; ++k) require_positive(radii[k], "make_ellipsoid", "radius");
  subdiv = std::clamp(subdiv, 0, 6);
  const float g = (1.0f + std::sqrt(5.0f)) / 2.0f;
  Soup s;
  for (const Vec3& p : {Vec3(-1, g, 0), Vec3(1, g, 0), Vec3(-1, -g, 0), Vec3(1, -g, 0), Vec3(0, -1, g), Vec3(0, 1, g),
                        Vec3(0, -1, -g), Vec3(0, 1, -g), Vec3(g, 0, -1), Vec3(g, 0, 1), Vec3(-g, 0, -1), Vec3(-g, 0, 1)})
    s.add(p.normalized());
  s.f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
         {11, 10, 2}, {10, 7, 6}, {7, 1, 8},   {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
         {3, 8, 9},   {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int level = 0; level < subdiv; ++level) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      const int id = s.add((s.v[a] + s.v[b]).normalized());
      mid.emplace(key, id);
      return id;
    };
    std::vector<Eigen::Vector3i> next;
    next.reserve(s.f.size() * 4);
    for (const auto& t : s.f) {
      const int ab = midpoint(t[0], t[1]), bc = midpoint(t[1], t[2]), ca = midpoint(t[2], t[0]);
      next.emplace_back(t[0], ab, ca);
      next.emplace_back(ab, t[1], bc);
      next.emplace_back(ca, bc, t[2]);
      next.emplace_back(ab, bc, ca);
    }
    s.f.swap(next);
  }
  for (auto& p : s.v) p = (p.array() * radii.array()).matrix();
  return to_mesh(s, "ellipsoid", false);
}

// ---------------------------------------------------------------------------------------------
// Surfaces of revolution.

Mesh make_lathe(const std::vector<Vec2>& profile_in, int segments, bool closed_loop) {
  if (profile_in.size() < 2 || (closed_loop && profile_in.size() < 3))
    throw InputError("make_lathe: the profile needs at least 2 points (3 for a closed loop)");
  segments = std::clamp(segments, 3, 512);
  float max_r = 0.0f, extent = 0.0f;
  for (const auto& p : profile_in) {
    if (!p.allFinite()) throw InputError("make_lathe: the profile has a non-finite point");
    if (p.x() < 0.0f) throw InputError("make_lathe: the profile has a negative radius");
    max_r = std::max(max_r, p.x());
  }
  for (size_t i = 1; i < profile_in.size(); ++i) extent = std::max(extent, (profile_in[i] - profile_in[0]).norm());
  require_positive(max_r, "make_lathe", "largest profile radius");
  const float eps = 1e-6f * std::max(max_r, extent);

  std::vector<Vec2> profile = profile_in;
  if (!closed_loop) {
    if (profile.front().x() > eps) profile.insert(profile.begin(), Vec2(0.0f, profile.front().y()));
    if (profile.back().x() > eps) profile.push_back(Vec2(0.0f, profile.back().y()));
    profile.front().x() = 0.0f;
    profile.back().x() = 0.0f;
  }
  // Split long segments to about the spacing of points around the largest ring, but into no
  // more than about 64 rings over the whole profile (long thin poles stay moderate).
  const size_t count = profile.size();
  const size_t seg_count = closed_loop ? count : count - 1;
  float perimeter = 0.0f;
  for (size_t i = 0; i < seg_count; ++i) perimeter += (profile[(i + 1) % count] - profile[i]).norm();
  const float spacing = std::max(2.0f * kPi * max_r / static_cast<float>(segments), perimeter / 64.0f);
  std::vector<Vec2> pts;
  for (size_t i = 0; i < seg_count; ++i) {
    const Vec2 a = profile[i], b = profile[(i + 1) % count];
    const float len = (b - a).norm();
    if (len <= eps) continue;
    const int pieces = std::max(1, static_cast<int>(std::ceil(len / spacing - 1e-3f)));
    for (int k = 0; k < pieces; ++k) pts.push_back(a + (b - a) * (static_cast<float>(k) / static_cast<float>(pieces)));
  }
  if (!closed_loop) pts.push_back(profile.back());
  const size_t first = closed_loop ? 0 : 1, last = closed_loop ? pts.size() : pts.size() - 1;
  if (last <= first) throw InputError("make_lathe: the profile encloses no area");
  std::vector<std::vector<Vec3>> rings;
  for (size_t i = first; i < last; ++i) {
    if (pts[i].x() <= eps) throw InputError("make_lathe: an interior profile point lies on the axis");
    std::vector<Vec3> ring(static_cast<size_t>(segments));
    for (int j = 0; j < segments; ++j) {
      const float th = 2.0f * kPi * static_cast<float>(j) / static_cast<float>(segments);
      ring[static_cast<size_t>(j)] = Vec3(pts[i].x() * std::cos(th), pts[i].y(), -pts[i].x() * std::sin(th));
    }
    rings.push_back(std::move(ring));
  }
  if (closed_loop) {
    if (rings.size() < 3) throw InputError("make_lathe: the closed profile needs at least 3 distinct points");
    return ring_surface(rings, nullptr, nullptr, true, "lathe");
  }
  const Vec3 p0(0.0f, pts.front().y(), 0.0f), p1(0.0f, pts.back().y(), 0.0f);
  return ring_surface(rings, &p0, &p1, false, "lathe");
}

Mesh make_frustum(float r_bottom, float r_top, float height, int segments) {
  require_positive(r_bottom, "make_frustum", "r_bottom");
  require_positive(r_top, "make_frustum", "r_top");
  require_positive(height, "make_frustum", "height");
  Mesh m = make_lathe({Vec2(0, 0), Vec2(r_bottom, 0), Vec2(r_top, height), Vec2(0, height)}, segments);
  m.nodes = {"frustum"};
  return m;
}

Mesh make_capsule(float radius, float length, int segments) {
  require_positive(radius, "make_capsule", "radius");
  require_positive(length, "make_capsule", "length");
  segments = std::clamp(segments, 3, 512);
  std::vector<Vec2> profile;
  const int arc = std::max(2, segments / 4);
  for (int k = 0; k <= arc; ++k) {  // bottom hemisphere, from the pole up to the equator
    const float a = -kPi / 2 + kPi / 2 * static_cast<float>(k) / static_cast<float>(arc);
    profile.emplace_back(radius * std::cos(a), radius * std::sin(a));
  }
  for (int k = 0; k <= arc; ++k) {  // top hemisphere
    const float a = kPi / 2 * static_cast<float>(k) / static_cast<float>(arc);
    profile.emplace_back(radius * std::cos(a), length + radius * std::sin(a));
  }
  profile.front().x() = 0.0f;
  profile.back().x() = 0.0f;
  Mesh m = make_lathe(profile, segments);
  m.nodes = {"capsule"};
  return m;
}

Mesh make_torus(float major_radius, float minor_radius, int major_segments, int minor_segments) {
  require_positive(major_radius, "make_torus", "major_radius");
  require_positive(minor_radius, "make_torus", "minor_radius");
  if (minor_radius >= major_radius) throw InputError("make_torus: minor_radius must be smaller than major_radius");
  major_segments = std::clamp(major_segments, 3, 512);
  minor_segments = std::clamp(minor_segments, 3, 512);
  std::vector<std::vector<Vec3>> rings;
  for (int i = 0; i < major_segments; ++i) {
    const float phi = 2.0f * kPi * static_cast<float>(i) / static_cast<float>(major_segments);
    std::vector<Vec3> ring;
    for (int j = 0; j < minor_segments; ++j) {
      const float th = 2.0f * kPi * static_cast<float>(j) / static_cast<float>(minor_segments);
      const float r = major_radius + minor_radius * std::cos(th);
      ring.emplace_back(r * std::cos(phi), minor_radius * std::sin(th), -r * std::sin(phi));
    }
    rings.push_back(std::move(ring));
  }
  return ring_surface(rings, nullptr, nullptr, true, "torus");
}

// ---------------------------------------------------------------------------------------------
// Swept shapes.

Mesh make_loft(const std::vector<std::vector<Vec3>>& rings, LoftCaps caps) {
  if (rings.size() < 2) throw InputError("make_loft: needs at least 2 rings");
  const size_t m = rings.front().size();
  if (m < 3) throw InputError("make_loft: rings need at least 3 points");
  for (const auto& r : rings) {
    if (r.size() != m) throw InputError("make_loft: all rings must have the same number of points");
    for (const auto& p : r)
      if (!p.allFinite()) throw InputError("make_loft: a ring has a non-finite point");
  }
  if (caps == LoftCaps::kStrip) {
    Soup s;
    const int n = static_cast<int>(rings.size()), mm = static_cast<int>(m);
    for (const auto& r : rings)
      for (const auto& p : r) s.add(p);
    auto id = [mm](int i, int j) { return i * mm + (j % mm); };
    for (int i = 0; i + 1 < n; ++i)
      for (int j = 0; j < mm; ++j) s.quad(id(i, j), id(i, j + 1), id(i + 1, j + 1), id(i + 1, j));
    // Zig-zag strip over ring i, wound like the ring (end cap) or against it (start cap), so
    // each cap edge runs opposite to the wall edge it shares.
    auto strip = [&](int i, bool reverse) {
      int l = 0, r = mm - 1;
      bool advance_left = true;
      while (r - l >= 2) {
        Eigen::Vector3i t = advance_left ? Eigen::Vector3i(id(i, l), id(i, l + 1), id(i, r))
                                         : Eigen::Vector3i(id(i, l), id(i, r - 1), id(i, r));
        if (advance_left)
          ++l;
        else
          --r;
        advance_left = !advance_left;
        if (reverse) std::swap(t[1], t[2]);
        s.f.push_back(t);
      }
    };
    strip(0, true);
    strip(n - 1, false);
    return to_mesh(s, "loft", true);
  }
  const Vec3 c0 = centroid(rings.front()), c1 = centroid(rings.back());
  auto start = flat_cap_rings(rings.front(), c0, cap_steps(rings.front(), c0));
  auto end = flat_cap_rings(rings.back(), c1, cap_steps(rings.back(), c1));
  return capped_rings(std::move(start), rings, end, c0, c1, "loft");
}

Mesh make_tube(const std::vector<Vec3>& path, const std::vector<float>& radii, const TubeOptions& options) {
  if (path.size() < 2) throw InputError("make_tube: the path needs at least 2 points");
  if (radii.size() != path.size()) throw InputError("make_tube: radii must have one entry per path point");
  for (size_t i = 0; i < path.size(); ++i) {
    if (!path[i].allFinite()) throw InputError("make_tube: the path has a non-finite point");
    require_positive(radii[i], "make_tube", "radius");
    if (i > 0 && (path[i] - path[i - 1]).norm() <= 1e-7f * (1.0f + path[i].norm()))
      throw InputError("make_tube: consecutive path points coincide");
  }
  require_positive(options.aspect, "make_tube", "aspect");
  const int segs = std::clamp(options.segments, 3, 512);
  const size_t n = path.size();
  std::vector<Vec3> tangent(n);
  for (size_t i = 0; i < n; ++i) {
    if (i == 0)
      tangent[i] = (path[1] - path[0]).normalized();
    else if (i == n - 1)
      tangent[i] = (path[n - 1] - path[n - 2]).normalized();
    else {
      Vec3 t = (path[i + 1] - path[i]).normalized() + (path[i] - path[i - 1]).normalized();
      tangent[i] = t.norm() > 1e-6f ? t.normalized() : (path[i + 1] - path[i]).normalized();
    }
  }
  // Parallel-transport frames from the first normal.
  Vec3 normal = options.up - options.up.dot(tangent[0]) * tangent[0];
  if (normal.norm() < 1e-4f) {
    const Vec3 alt = std::abs(tangent[0].x()) < 0.9f ? Vec3::UnitX() : Vec3::UnitY();
    normal = alt - alt.dot(tangent[0]) * tangent[0];
  }
  normal.normalize();
  std::vector<std::vector<Vec3>> rings(n);
  for (size_t i = 0; i < n; ++i) {
    if (i > 0) {
      const Vec3 axis = tangent[i - 1].cross(tangent[i]);
      const float sin_a = axis.norm(), cos_a = tangent[i - 1].dot(tangent[i]);
      if (sin_a > 1e-7f) normal = Eigen::AngleAxisf(std::atan2(sin_a, cos_a), axis / sin_a) * normal;
      normal = (normal - normal.dot(tangent[i]) * tangent[i]).normalized();
    }
    const Vec3 binormal = tangent[i].cross(normal);
    rings[i].resize(static_cast<size_t>(segs));
    for (int j = 0; j < segs; ++j) {
      const float th = 2.0f * kPi * static_cast<float>(j) / static_cast<float>(segs);
      rings[i][static_cast<size_t>(j)] =
          path[i] + radii[i] * (std::cos(th) * normal + options.aspect * std::sin(th) * binormal);
    }
  }
  std::vector<std::vector<Vec3>> start, end;
  Vec3 p0 = path.front(), p1 = path.back();
  if (options.round_caps) {
    const int steps = std::max(2, segs / 4);
    auto dome = [&](const std::vector<Vec3>& ring, const Vec3& c, const Vec3& outward, float r,
                    std::vector<std::vector<Vec3>>& out) {
      for (int k = 1; k < steps; ++k) {
        const float a = kPi / 2 * static_cast<float>(k) / static_cast<float>(steps);
        std::vector<Vec3> rr;
        for (const auto& p : ring) rr.push_back(c + std::cos(a) * (p - c) + std::sin(a) * r * outward);
        out.push_back(std::move(rr));
      }
      return c + r * outward;
    };
    p0 = dome(rings.front(), path.front(), -tangent.front(), radii.front(), start);
    p1 = dome(rings.back(), path.back(), tangent.back(), radii.back(), end);
  } else {
    start = flat_cap_rings(rings.front(), p0, cap_steps(rings.front(), p0));
    end = flat_cap_rings(rings.back(), p1, cap_steps(rings.back(), p1));
  }
  return capped_rings(std::move(start), rings, end, p0, p1, "tube");
}

std::vector<Vec2> airfoil_section(float thickness, int points) {
  require_positive(thickness, "airfoil_section", "thickness");
  const int half = std::max(4, points / 2);
  // NACA 00xx half-thickness with the closed-trailing-edge coefficient (-0.1036).
  auto h = [thickness](float x) {
    const float y = 5.0f * thickness *
                    (0.2969f * std::sqrt(x) - 0.1260f * x - 0.3516f * x * x + 0.2843f * x * x * x -
                     0.1036f * x * x * x * x);
    return std::max(y, 0.0f);
  };
  // x = (k / half)^1.5: the thickness grows like sqrt(x), so points are about evenly spaced
  // along the surface near the rounded leading edge, and evenly in x towards the sharp trailing
  // edge. (Cosine spacing or a blunt trailing edge give rows of slivers along the span.)
  auto xs = [half](int k) { return std::pow(static_cast<float>(k) / static_cast<float>(half), 1.5f); };
  std::vector<Vec2> out;
  out.reserve(static_cast<size_t>(2 * half));
  out.emplace_back(1.0f, 0.0f);                                          // trailing edge
  for (int k = half - 1; k >= 0; --k) out.emplace_back(xs(k), h(xs(k)));  // upper, to the leading edge
  for (int k = 1; k < half; ++k) out.emplace_back(xs(k), -h(xs(k)));      // lower, back to the trailing edge
  return out;
}

std::vector<Vec3> bezier(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3, int n) {
  n = std::max(2, n);
  std::vector<Vec3> out;
  out.reserve(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const float t = static_cast<float>(i) / static_cast<float>(n - 1), u = 1.0f - t;
    out.push_back(u * u * u * p0 + 3 * u * u * t * p1 + 3 * u * t * t * p2 + t * t * t * p3);
  }
  return out;
}

}  // namespace inspire::synth
