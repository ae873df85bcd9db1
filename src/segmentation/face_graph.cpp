#include "segmentation/face_graph.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <string>
#include <unordered_map>

#include "core/error.h"

namespace inspire {

namespace {

struct Dsu {
  std::vector<int> p;
  explicit Dsu(int n) : p(static_cast<size_t>(n)) { std::iota(p.begin(), p.end(), 0); }
  int find(int x) {
    while (p[static_cast<size_t>(x)] != x) x = p[static_cast<size_t>(x)] = p[static_cast<size_t>(p[static_cast<size_t>(x)])];
    return x;
  }
  void unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a != b) p[static_cast<size_t>(std::max(a, b))] = std::min(a, b);
  }
};

struct Key3 {
  std::int64_t q[3] = {0, 0, 0};
  bool operator==(const Key3& o) const { return q[0] == o.q[0] && q[1] == o.q[1] && q[2] == o.q[2]; }
};
struct Key3Hash {
  size_t operator()(const Key3& k) const {
    std::uint64_t h = 1469598103934665603ull;
    for (auto v : k.q) {
      h = (h ^ static_cast<std::uint64_t>(v)) * 1099511628211ull;
      h ^= h >> 29;
    }
    return static_cast<size_t>(h);
  }
};

struct HalfEdge {
  std::uint64_t key;
  int face;
  bool forward;  // traversed from the smaller to the larger welded id
};

}  // namespace

namespace {

void check_face_indices(const Mesh& mesh) {
  const int nf = mesh.num_faces(), nv = mesh.num_vertices();
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.F(f, k) < 0 || mesh.F(f, k) >= nv)
        throw InputError("mesh: face " + std::to_string(f) + " refers to vertex " + std::to_string(mesh.F(f, k)) +
                         " of " + std::to_string(nv));
}

// Welds vertices on a grid of cell = tolerance * diagonal (double precision: huge or tiny
// coordinates neither overflow nor collapse); tolerance 0: bit-identical positions only.
std::vector<int> weld_vertices(const Mesh& mesh, float weld_tolerance) {
  const int nv = mesh.num_vertices();
  std::vector<int> id(static_cast<size_t>(nv), 0);
  if (nv == 0) return id;
  Eigen::Vector3d lo = mesh.V.colwise().minCoeff().transpose().cast<double>();
  Eigen::Vector3d hi = mesh.V.colwise().maxCoeff().transpose().cast<double>();
  const double diag = (hi - lo).norm();
  double cell = weld_tolerance > 0 && diag > 0 && std::isfinite(diag) ? weld_tolerance * diag : 0.0;
  std::unordered_map<Key3, int, Key3Hash> ids;
  ids.reserve(static_cast<size_t>(nv));
  int next = 0;
  for (int v = 0; v < nv; ++v) {
    Key3 key;
    for (int d = 0; d < 3; ++d) {
      if (cell > 0) {
        key.q[d] = static_cast<std::int64_t>(std::llround((static_cast<double>(mesh.V(v, d)) - lo[d]) / cell));
      } else {
        float x = mesh.V(v, d);
        if (x == 0.0f) x = 0.0f;  // -0 welds with +0
        std::uint32_t bits;
        std::memcpy(&bits, &x, 4);
        key.q[d] = bits;
      }
    }
    auto [it, fresh] = ids.try_emplace(key, next);
    if (fresh) ++next;
    id[static_cast<size_t>(v)] = it->second;
  }
  return id;
}

// Area, centroid and unit normal of every face; degenerate_free false when a face has no area.
void face_geometry(const Mesh& mesh, FaceGraph& g) {
  const int nf = mesh.num_faces();
  g.area.assign(static_cast<size_t>(nf), 0.0f);
  g.centroid.resize(nf, 3);
  g.normal.resize(nf, 3);
  for (int f = 0; f < nf; ++f) {
    const Vec3 a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    const Vec3 cr = (b - a).cross(c - a);
    const float len = cr.norm();
    g.area[static_cast<size_t>(f)] = 0.5f * len;
    g.centroid.row(f) = (a + b + c) / 3.0f;
    g.normal.row(f) = (len > 0 && std::isfinite(len)) ? Vec3(cr / len) : Vec3::Zero();
    if (!(len > 0)) g.degenerate_free = false;
  }
}

// Pieces: faces sharing a welded vertex, numbered in order of their first face.
void label_pieces(const Mesh& mesh, FaceGraph& g) {
  const int nf = mesh.num_faces();
  int maxid = 0;
  for (int v : g.vertex_id) maxid = std::max(maxid, v);
  Dsu dsu(maxid + 1);
  for (int f = 0; f < nf; ++f) {
    const int a = g.vertex_id[static_cast<size_t>(mesh.F(f, 0))], b = g.vertex_id[static_cast<size_t>(mesh.F(f, 1))],
              c = g.vertex_id[static_cast<size_t>(mesh.F(f, 2))];
    dsu.unite(a, b);
    dsu.unite(a, c);
  }
  std::unordered_map<int, int> root_piece;
  g.piece.assign(static_cast<size_t>(nf), 0);
  for (int f = 0; f < nf; ++f) {
    const int r = dsu.find(g.vertex_id[static_cast<size_t>(mesh.F(f, 0))]);
    auto [it, fresh] = root_piece.try_emplace(r, static_cast<int>(root_piece.size()));
    g.piece[static_cast<size_t>(f)] = it->second;
  }
  g.num_pieces = static_cast<int>(root_piece.size());
}

// The welded edges of every face, sorted by edge key, then face.
std::vector<HalfEdge> half_edges(const Mesh& mesh, const FaceGraph& g) {
  const int nf = mesh.num_faces();
  std::vector<HalfEdge> he;
  he.reserve(static_cast<size_t>(nf) * 3);
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const int u = g.vertex_id[static_cast<size_t>(mesh.F(f, k))], v = g.vertex_id[static_cast<size_t>(mesh.F(f, (k + 1) % 3))];
      if (u == v) continue;
      const std::uint64_t key = (static_cast<std::uint64_t>(std::min(u, v)) << 32) | static_cast<std::uint32_t>(std::max(u, v));
      he.push_back({key, f, u < v});
    }
  std::sort(he.begin(), he.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.key < y.key || (x.key == y.key && x.face < y.face);
  });
  return he;
}

// The dual edge between the faces of two half-edges of one welded edge (none within a face).
void add_dual_edge(const HalfEdge& x, const HalfEdge& y, const Mesh& m, FaceGraph& g) {
  if (x.face == y.face) return;
  FaceEdge e;
  e.f = std::min(x.face, y.face);
  e.g = std::max(x.face, y.face);
  const bool flip = x.forward == y.forward;
  const Vec3 nf_ = g.normal.row(e.f), ng = flip ? Vec3(-g.normal.row(e.g).transpose()) : Vec3(g.normal.row(e.g).transpose());
  e.cos_angle = (nf_.squaredNorm() > 0 && ng.squaredNorm() > 0) ? nf_.dot(ng) : 1.0f;
  const Vec3 d = g.centroid.row(e.g) - g.centroid.row(e.f);
  e.concave = d.dot(nf_) > 1e-7f * d.norm();
  // Edge length from the face's own vertices.
  float len = 0;
  for (int k = 0; k < 3; ++k) {
    const int a = m.F(x.face, k), b = m.F(x.face, (k + 1) % 3);
    const int ia = g.vertex_id[static_cast<size_t>(a)], ib = g.vertex_id[static_cast<size_t>(b)];
    const std::uint64_t key = (static_cast<std::uint64_t>(std::min(ia, ib)) << 32) | static_cast<std::uint32_t>(std::max(ia, ib));
    if (key == x.key) len = (m.V.row(a) - m.V.row(b)).norm();
  }
  e.length = std::isfinite(len) ? len : 0.0f;
  g.edges.push_back(e);
}

// Dual edges between faces sharing a welded edge, sorted and unique.
void dual_edges(const Mesh& mesh, const std::vector<HalfEdge>& he, FaceGraph& g) {
  for (size_t i = 0; i < he.size();) {
    size_t j = i;
    while (j < he.size() && he[j].key == he[i].key) ++j;
    const size_t m = j - i;
    if (m <= 8) {
      for (size_t a = i; a < j; ++a)
        for (size_t b = a + 1; b < j; ++b) add_dual_edge(he[a], he[b], mesh, g);
    } else {  // heavily non-manifold (stacked duplicates): a chain keeps it linear
      for (size_t a = i; a + 1 < j; ++a) add_dual_edge(he[a], he[a + 1], mesh, g);
    }
    i = j;
  }
  std::sort(g.edges.begin(), g.edges.end(), [](const FaceEdge& x, const FaceEdge& y) { return x.f < y.f || (x.f == y.f && x.g < y.g); });
  g.edges.erase(std::unique(g.edges.begin(), g.edges.end(), [](const FaceEdge& x, const FaceEdge& y) { return x.f == y.f && x.g == y.g; }),
                g.edges.end());
}

// Consistent orientation: flood over manifold edges (exactly two faces), flipping across edges
// both faces traverse the same way; each patch's signed volume about its centroid decides outward.
void orient_consistently(const Mesh& mesh, const std::vector<HalfEdge>& he, FaceGraph& g) {
  const int nf = mesh.num_faces();
  std::vector<std::vector<std::pair<int, bool>>> nb(static_cast<size_t>(nf));
  for (size_t i = 0; i < he.size();) {
    size_t j = i;
    while (j < he.size() && he[j].key == he[i].key) ++j;
    if (j - i == 2 && he[i].face != he[i + 1].face) {
      const bool flip = he[i].forward == he[i + 1].forward;
      nb[static_cast<size_t>(he[i].face)].push_back({he[i + 1].face, flip});
      nb[static_cast<size_t>(he[i + 1].face)].push_back({he[i].face, flip});
    }
    i = j;
  }
  g.orientation.assign(static_cast<size_t>(nf), 0);
  std::vector<int> stack;
  std::vector<int> comp;
  for (int s0 = 0; s0 < nf; ++s0) {
    if (g.orientation[static_cast<size_t>(s0)] != 0) continue;
    g.orientation[static_cast<size_t>(s0)] = 1;
    stack.assign(1, s0);
    comp.clear();
    while (!stack.empty()) {
      const int f = stack.back();
      stack.pop_back();
      comp.push_back(f);
      for (const auto& [h, flip] : nb[static_cast<size_t>(f)]) {
        if (g.orientation[static_cast<size_t>(h)] != 0) continue;
        g.orientation[static_cast<size_t>(h)] = static_cast<signed char>(flip ? -g.orientation[static_cast<size_t>(f)]
                                                                              : g.orientation[static_cast<size_t>(f)]);
        stack.push_back(h);
      }
    }
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    double wsum = 0;
    for (int f : comp) {
      c += g.area[static_cast<size_t>(f)] * g.centroid.row(f).transpose().cast<double>();
      wsum += g.area[static_cast<size_t>(f)];
    }
    if (wsum > 0) c /= wsum;
    double vol = 0;
    for (int f : comp) {
      const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)).transpose().cast<double>() - c;
      const Eigen::Vector3d b = mesh.V.row(mesh.F(f, 1)).transpose().cast<double>() - c;
      const Eigen::Vector3d d = mesh.V.row(mesh.F(f, 2)).transpose().cast<double>() - c;
      vol += g.orientation[static_cast<size_t>(f)] * a.dot(b.cross(d));
    }
    if (vol < 0)
      for (int f : comp) g.orientation[static_cast<size_t>(f)] = static_cast<signed char>(-g.orientation[static_cast<size_t>(f)]);
  }
}

// CSR adjacency (offset, adj, adj_edge) of the dual edges.
void build_adjacency(int nf, FaceGraph& g) {
  g.offset.assign(static_cast<size_t>(nf) + 1, 0);
  for (const auto& e : g.edges) {
    ++g.offset[static_cast<size_t>(e.f) + 1];
    ++g.offset[static_cast<size_t>(e.g) + 1];
  }
  for (int f = 0; f < nf; ++f) g.offset[static_cast<size_t>(f) + 1] += g.offset[static_cast<size_t>(f)];
  g.adj.assign(static_cast<size_t>(g.offset.back()), 0);
  g.adj_edge.assign(g.adj.size(), 0);
  std::vector<int> fill(g.offset.begin(), g.offset.end() - 1);
  for (size_t k = 0; k < g.edges.size(); ++k) {
    const auto& e = g.edges[k];
    g.adj[static_cast<size_t>(fill[static_cast<size_t>(e.f)])] = e.g;
    g.adj_edge[static_cast<size_t>(fill[static_cast<size_t>(e.f)]++)] = static_cast<int>(k);
    g.adj[static_cast<size_t>(fill[static_cast<size_t>(e.g)])] = e.f;
    g.adj_edge[static_cast<size_t>(fill[static_cast<size_t>(e.g)]++)] = static_cast<int>(k);
  }
}

// Dihedral cosine and concavity of every edge with the consistent orientation.
void classify_edges(FaceGraph& g) {
  for (auto& e : g.edges) {
    const Vec3 nf_ = g.normal.row(e.f) * static_cast<float>(g.orientation[static_cast<size_t>(e.f)]);
    const Vec3 ng = g.normal.row(e.g) * static_cast<float>(g.orientation[static_cast<size_t>(e.g)]);
    if (nf_.squaredNorm() > 0 && ng.squaredNorm() > 0) e.cos_angle = nf_.dot(ng);
    const Vec3 d = g.centroid.row(e.g) - g.centroid.row(e.f);
    e.concave = d.dot(nf_) - d.dot(ng) > 1e-6f * d.norm();
  }
}

}  // namespace

FaceGraph build_face_graph(const Mesh& mesh, const FaceGraphOptions& options) {
  check_face_indices(mesh);
  FaceGraph g;
  g.num_faces = mesh.num_faces();
  g.vertex_id = weld_vertices(mesh, options.weld_tolerance);
  face_geometry(mesh, g);
  label_pieces(mesh, g);
  const std::vector<HalfEdge> he = half_edges(mesh, g);
  dual_edges(mesh, he, g);
  orient_consistently(mesh, he, g);
  build_adjacency(g.num_faces, g);
  classify_edges(g);
  return g;
}

std::vector<int> face_label_components(const FaceGraph& graph, const std::vector<int>& labels, int* count) {
  const int n = graph.num_faces;
  std::vector<int> comp(static_cast<size_t>(n), -1);
  std::vector<int> stack;
  int c = 0;
  for (int s = 0; s < n; ++s) {
    if (comp[static_cast<size_t>(s)] >= 0) continue;
    comp[static_cast<size_t>(s)] = c;
    stack.assign(1, s);
    while (!stack.empty()) {
      const int u = stack.back();
      stack.pop_back();
      for (int e = graph.offset[static_cast<size_t>(u)]; e < graph.offset[static_cast<size_t>(u) + 1]; ++e) {
        const int v = graph.adj[static_cast<size_t>(e)];
        if (comp[static_cast<size_t>(v)] < 0 && labels[static_cast<size_t>(v)] == labels[static_cast<size_t>(u)]) {
          comp[static_cast<size_t>(v)] = c;
          stack.push_back(v);
        }
      }
    }
    ++c;
  }
  if (count) *count = c;
  return comp;
}

}  // namespace inspire
