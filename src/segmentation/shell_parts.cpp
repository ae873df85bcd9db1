#include "segmentation/shell_parts.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>

#include "geometry/ray_scene.h"

namespace inspire {

namespace {

std::size_t at(int i) { return static_cast<std::size_t>(i); }

// The node most of each piece's area comes from (-1 without nodes).
std::vector<int> piece_nodes(const Mesh& mesh, const FaceGraph& g) {
  std::vector<int> node(at(g.num_pieces), -1);
  if (static_cast<int>(mesh.face_node.size()) != mesh.num_faces()) return node;
  std::vector<std::map<int, double>> votes(at(g.num_pieces));
  for (int f = 0; f < mesh.num_faces(); ++f) votes[at(g.piece[at(f)])][mesh.face_node[at(f)]] += g.area[at(f)] + 1e-30;
  for (int p = 0; p < g.num_pieces; ++p) {
    double best = -1;
    for (const auto& [n, a] : votes[at(p)])
      if (a > best) {
        best = a;
        node[at(p)] = n;
      }
  }
  return node;
}

// The faces of `mesh` whose piece passes `keep`, as one mesh over the same vertices, and the
// piece of each of its faces.
struct SubMesh {
  Mesh mesh;
  std::vector<int> piece;
};
template <class Keep>
SubMesh faces_of(const Mesh& mesh, const FaceGraph& g, Keep keep) {
  SubMesh s;
  s.mesh.V = mesh.V;
  std::vector<int> faces;
  for (int f = 0; f < mesh.num_faces(); ++f)
    if (keep(g.piece[at(f)])) faces.push_back(f);
  s.mesh.F.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t k = 0; k < faces.size(); ++k) {
    s.mesh.F.row(static_cast<Eigen::Index>(k)) = mesh.F.row(faces[k]);
    s.piece.push_back(g.piece[at(faces[k])]);
  }
  return s;
}

// The nearest distance from `points` to the surface of `target`, and the piece it lies on.
std::pair<float, int> nearest_piece(const std::vector<Vec3>& points, const SubMesh& target, const RayScene& scene) {
  std::pair<float, int> best{std::numeric_limits<float>::infinity(), -1};
  for (const Vec3& p : points) {
    const ClosestPoint c = scene.closest_point(p, best.first);
    if (c.found() && (best.second < 0 || c.distance < best.first)) best = {c.distance, target.piece[at(c.face)]};
  }
  return best;
}

// For every piece: the part (a piece of at least min_shell_share) it belongs to. A small piece
// joins the part whose surface comes nearest to its vertices, or one of its own node no farther
// than node_slack times that.
std::vector<int> owners(const Mesh& mesh, const FaceGraph& g, const std::vector<char>& big, const ShellPartsOptions& o) {
  const int np = g.num_pieces;
  std::vector<int> owner(at(np), -1);
  std::vector<std::vector<Vec3>> points(at(np));  // vertices of each small piece
  std::vector<char> seen(at(mesh.num_vertices()), 0);
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const int p = g.piece[at(f)];
    if (big[at(p)]) continue;
    for (int k = 0; k < 3; ++k)
      if (!seen[at(mesh.F(f, k))]) {
        seen[at(mesh.F(f, k))] = 1;
        points[at(p)].push_back(mesh.V.row(mesh.F(f, k)));
      }
  }
  const SubMesh parts = faces_of(mesh, g, [&](int p) { return big[at(p)] != 0; });
  const RayScene scene(parts.mesh);
  const std::vector<int> node = piece_nodes(mesh, g);
  std::map<int, std::pair<SubMesh, std::unique_ptr<RayScene>>> by_node;  // the parts of one node
  for (int p = 0; p < np; ++p) {
    if (big[at(p)]) {
      owner[at(p)] = p;
      continue;
    }
    const auto [d, nearest] = nearest_piece(points[at(p)], parts, scene);
    owner[at(p)] = nearest;
    if (node[at(p)] < 0 || nearest < 0 || node[at(nearest)] == node[at(p)]) continue;
    auto it = by_node.find(node[at(p)]);
    if (it == by_node.end()) {
      SubMesh own = faces_of(mesh, g, [&](int q) { return big[at(q)] && node[at(q)] == node[at(p)]; });
      auto own_scene = std::make_unique<RayScene>(own.mesh);
      it = by_node.emplace(node[at(p)], std::make_pair(std::move(own), std::move(own_scene))).first;
    }
    if (it->second.first.piece.empty()) continue;
    const auto [dn, own] = nearest_piece(points[at(p)], it->second.first, *it->second.second);
    if (own >= 0 && dn <= o.node_slack * std::max(d, 1e-12f)) owner[at(p)] = own;
  }
  return owner;
}

}  // namespace

ShellPartsResult shell_parts(const Mesh& mesh, const FaceGraph& g, const std::vector<int>& sdf, const ShellPartsOptions& o) {
  ShellPartsResult r;
  r.face_segment = sdf;
  r.num_segments = sdf.empty() ? 0 : *std::max_element(sdf.begin(), sdf.end()) + 1;
  r.shells = g.num_pieces;
  if (!o.enabled || g.num_pieces < 2 || static_cast<int>(sdf.size()) != mesh.num_faces()) return r;
  const int np = g.num_pieces;
  std::vector<double> area(at(np), 0.0);
  double total = 0;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    area[at(g.piece[at(f)])] += g.area[at(f)];
    total += g.area[at(f)];
  }
  if (!(total > 0)) return r;
  std::vector<char> big(at(np), 0);
  double covered = 0;
  for (int p = 0; p < np; ++p)
    if (area[at(p)] >= o.min_shell_share * total) {
      big[at(p)] = 1;
      ++r.parts;
      covered += area[at(p)];
    }
  if (r.parts < 2 || r.parts > o.max_parts || covered < o.min_coverage * total) return r;

  const std::vector<int> owner = owners(mesh, g, big, o);
  // Within a large shell (a body), its SDF segments; their slivers join its largest one.
  std::map<std::pair<int, int>, double> sdf_area;  // (part, SDF segment) -> area
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const int p = owner[at(g.piece[at(f)])];
    if (area[at(p)] >= o.organic_share * total) sdf_area[{p, sdf[at(f)]}] += g.area[at(f)];
  }
  std::map<int, int> largest;  // part -> its largest SDF segment
  for (const auto& [key, a] : sdf_area)
    if (!largest.count(key.first) || a > sdf_area[{key.first, largest[key.first]}]) largest[key.first] = key.second;
  std::map<std::pair<int, int>, int> label;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const int p = owner[at(g.piece[at(f)])];
    int s = -1;
    if (const auto it = largest.find(p); it != largest.end()) {
      s = sdf[at(f)];
      if (sdf_area[{p, s}] < o.min_sdf_share * area[at(p)]) s = it->second;
    }
    const auto [it, fresh] = label.emplace(std::make_pair(p, s), static_cast<int>(label.size()));
    r.face_segment[at(f)] = it->second;
  }
  r.num_segments = static_cast<int>(label.size());
  r.applied = true;
  return r;
}

double split_shell_share(const FaceGraph& g, const std::vector<int>& face_segment, double min_share, int* shells) {
  std::vector<double> area(at(g.num_pieces), 0.0);
  std::vector<std::map<int, double>> by_segment(at(g.num_pieces));
  double total = 0;
  for (int f = 0; f < g.num_faces && f < static_cast<int>(face_segment.size()); ++f) {
    const int p = g.piece[at(f)];
    area[at(p)] += g.area[at(f)];
    by_segment[at(p)][face_segment[at(f)]] += g.area[at(f)];
    total += g.area[at(f)];
  }
  int counted = 0, split = 0;
  for (int p = 0; p < g.num_pieces; ++p) {
    if (!(total > 0) || area[at(p)] < min_share * total) continue;
    ++counted;
    double largest = 0;
    for (const auto& [s, a] : by_segment[at(p)]) largest = std::max(largest, a);
    split += largest < 0.9 * area[at(p)];
  }
  if (shells) *shells = counted;
  return counted ? static_cast<double>(split) / counted : 0.0;
}

}  // namespace inspire
