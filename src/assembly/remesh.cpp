#include "assembly/remesh.h"

// Header-only CGAL without GMP/MPFR: no extra link dependency; exact predicate fallbacks use
// CGAL's own multiprecision types (remeshing rarely needs them).
#ifndef CGAL_NO_GMP
#define CGAL_NO_GMP 1
#endif

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/remesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Surface_mesh.h>

#include <array>
#include <chrono>
#include <cmath>
#include <set>
#include <utility>

#include "core/error.h"
#include "geometry/ray_scene.h"

namespace inspire {

namespace PMP = CGAL::Polygon_mesh_processing;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;

float mean_edge_length(const Mesh& mesh) {
  std::set<std::pair<int, int>> edges;
  double sum = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int j = 0; j < 3; ++j) {
      const int a = mesh.F(f, j), b = mesh.F(f, (j + 1) % 3);
      if (edges.insert(std::minmax(a, b)).second) sum += (mesh.V.row(a) - mesh.V.row(b)).norm();
    }
  return edges.empty() ? 0.0f : static_cast<float>(sum / static_cast<double>(edges.size()));
}

RemeshResult remesh(const Mesh& part, const RemeshOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (part.num_faces() == 0) throw InputError("remesh: the part has no faces");
  if (!(o.target_edge_length > 0) || !std::isfinite(o.target_edge_length))
    throw InputError("remesh: the target edge length must be positive");
  if (!part.V.allFinite()) throw InputError("remesh: the part has NaN or infinite coordinates");
  if (part.F.minCoeff() < 0 || part.F.maxCoeff() >= part.num_vertices())
    throw InputError("remesh: a face of the part indexes a vertex that does not exist");
  RemeshResult res;
  res.target_edge_length = o.target_edge_length;
  res.mean_edge_before = mean_edge_length(part);

  // Soup -> oriented manifold surface mesh (duplicates vertices where the soup is non-manifold).
  std::vector<Kernel::Point_3> points;
  points.reserve(static_cast<std::size_t>(part.num_vertices()));
  for (Eigen::Index i = 0; i < part.V.rows(); ++i) points.emplace_back(part.V(i, 0), part.V(i, 1), part.V(i, 2));
  std::vector<std::array<std::size_t, 3>> polygons;
  polygons.reserve(static_cast<std::size_t>(part.num_faces()));
  for (Eigen::Index f = 0; f < part.F.rows(); ++f)
    polygons.push_back({static_cast<std::size_t>(part.F(f, 0)), static_cast<std::size_t>(part.F(f, 1)),
                        static_cast<std::size_t>(part.F(f, 2))});
  PMP::repair_polygon_soup(points, polygons);
  PMP::orient_polygon_soup(points, polygons);
  SurfaceMesh sm;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, sm);
  if (sm.number_of_faces() == 0) throw InputError("remesh: the part has only degenerate faces");
  auto constrained = sm.add_property_map<SurfaceMesh::Edge_index, bool>("e:constrained", false).first;
  if (o.protect_boundary)
    for (auto e : sm.edges())
      if (sm.is_border(e)) constrained[e] = true;
  PMP::isotropic_remeshing(faces(sm), static_cast<double>(o.target_edge_length), sm,
                           CGAL::parameters::number_of_iterations(o.iterations)
                               .edge_is_constrained_map(constrained)
                               .protect_constraints(o.protect_boundary));
  sm.collect_garbage();

  Mesh out;
  out.V.resize(static_cast<Eigen::Index>(sm.number_of_vertices()), 3);
  std::vector<int> index(sm.num_vertices(), -1);
  int k = 0;
  for (auto v : sm.vertices()) {
    const auto& p = sm.point(v);
    out.V.row(k) = Vec3(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
    index[v.idx()] = k++;
  }
  out.F.resize(static_cast<Eigen::Index>(sm.number_of_faces()), 3);
  int fi = 0;
  for (auto f : sm.faces()) {
    int j = 0;
    for (auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
      if (j < 3) out.F(fi, j) = index[v.idx()];
      ++j;
    }
    ++fi;
  }
  // Orientation as in the input: orient_polygon_soup picks a side per component; faces whose
  // normal disagrees with the nearest input face's (by area) decide whether to flip all.
  {
    const RayScene scene(part);
    const MatX3f& in_n = scene.face_normals();
    double agree = 0;
    for (Eigen::Index f = 0; f < out.F.rows(); ++f) {
      const Vec3 a = out.V.row(out.F(f, 0)), b = out.V.row(out.F(f, 1)), c = out.V.row(out.F(f, 2));
      const Vec3 n = (b - a).cross(c - a);
      const ClosestPoint cp = scene.closest_point((a + b + c) / 3.0f);
      if (cp.found()) agree += n.dot(in_n.row(cp.face).transpose());
    }
    if (agree < 0)
      for (Eigen::Index f = 0; f < out.F.rows(); ++f) std::swap(out.F(f, 1), out.F(f, 2));
  }
  out.nodes = {"part"};
  out.face_node.assign(static_cast<std::size_t>(out.num_faces()), 0);
  res.mesh = std::move(out);
  res.mean_edge_after = mean_edge_length(res.mesh);
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

RemeshResult remesh_to_match(const Mesh& part, const Mesh& reference, const RemeshOptions& options) {
  if (reference.num_faces() == 0) throw InputError("remesh: the reference mesh has no faces");
  RemeshOptions o = options;
  if (!(o.target_edge_length > 0)) o.target_edge_length = mean_edge_length(reference);
  return remesh(part, o);
}

}  // namespace inspire
