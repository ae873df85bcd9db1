#include "segmentation/convex_hull.h"

// QhullQh (the C++ interface's qhT) rather than a bare qhT: libqhullcpp, linked into this
// library, replaces qh_fprintf with one that requires it. The rest of libqhullcpp's headers do
// not compile as C++20, so the C entry points are driven directly, as Qhull::runQhull does.
#include <libqhullcpp/QhullQh.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

namespace inspire {

double ConvexHull::depth(const Vec3& x) const {
  if (!valid || planes.empty()) return -std::numeric_limits<double>::infinity();
  double d = std::numeric_limits<double>::infinity();
  for (const auto& p : planes) d = std::min(d, -(p[0] * x.x() + p[1] * x.y() + p[2] * x.z() + p[3]));
  return d;
}

double ConvexHull::facing_depth(const Vec3& x, const Vec3& n) const {
  if (!valid || planes.empty()) return 0.0;
  double d = std::numeric_limits<double>::infinity();
  const Eigen::Vector4d* best = nullptr;
  for (const auto& p : planes) {
    const double v = -(p[0] * x.x() + p[1] * x.y() + p[2] * x.z() + p[3]);
    if (v < d) {
      d = v;
      best = &p;
    }
  }
  if (!best || d <= 0) return 0.0;
  const double facing = (*best)[0] * n.x() + (*best)[1] * n.y() + (*best)[2] * n.z();
  return facing > 0 ? d : 0.0;
}

namespace {

// Index of the first facet with the smallest v_j = -(a_j x + b_j y + c_j z + d_j) (the depth
// of x under facet j), the planes stored as columns padded to a multiple of 4 (padding planes
// give +inf); v receives every v_j. Same arithmetic, in the same order, as depth().
__attribute__((target_clones("avx2", "default"))) int nearest_facet(const double* a, const double* b, const double* c,
                                                                    const double* d, int count4, double x, double y,
                                                                    double z, double* v) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  double m[4] = {inf, inf, inf, inf};
  for (int j = 0; j < count4; j += 4)
    for (int l = 0; l < 4; ++l) {
      const double t = -(a[j + l] * x + b[j + l] * y + c[j + l] * z + d[j + l]);
      v[j + l] = t;
      m[l] = t < m[l] ? t : m[l];
    }
  const double lo = std::min(std::min(m[0], m[1]), std::min(m[2], m[3]));
  for (int j = 0; j < count4; ++j)
    if (v[j] == lo) return j;
  return -1;
}

// The largest n . x + d over points stored as columns (x, y, z) padded to a multiple of 4:
// how far the highest point lies above the plane. Same arithmetic as QuickHull::dist.
__attribute__((target_clones("avx2", "default"))) double highest_above(double nx, double ny, double nz, double d,
                                                                       const double* x, const double* y, const double* z,
                                                                       int count4) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  double m[4] = {-inf, -inf, -inf, -inf};
  for (int j = 0; j < count4; j += 4)
    for (int l = 0; l < 4; ++l) {
      const double t = nx * x[j + l] + ny * y[j + l] + nz * z[j + l] + d;
      m[l] = t > m[l] ? t : m[l];
    }
  return std::max(std::max(m[0], m[1]), std::max(m[2], m[3]));
}

// Qhull: the fallback when the quickhull below meets a configuration it does not trust.
ConvexHull qhull_hull(const MatX3f& points, const std::vector<int>& subset) {
  ConvexHull h;
  h.vertices = subset;
  if (subset.size() < 4) return h;
  std::vector<double> pts;
  pts.reserve(subset.size() * 3);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (int i : subset) {
    for (int d = 0; d < 3; ++d) {
      const double v = points(i, d);
      pts.push_back(v);
      lo[d] = std::min(lo[d], v);
      hi[d] = std::max(hi[d], v);
    }
  }
  if (!((hi - lo).maxCoeff() > 0) || !(hi - lo).allFinite()) return h;  // coincident or non-finite
  auto storage = std::make_unique<orgQhull::QhullQh>();
  qhT* qh = storage.get();
  char command[] = "qhull";
  ConvexHull out;
  out.vertices.reserve(subset.size());
  bool ran = false;
  {
    QH_TRY_NO_THROW_(qh) {
      // Only plain C calls and writes to objects that outlive this block (longjmp on error).
      qh_initflags(qh, command);
      qh_init_B(qh, pts.data(), static_cast<int>(subset.size()), 3, False);
      qh_qhull(qh);
      qh_getarea(qh, qh->facet_list);
      out.volume = qh->totvol;
      out.area = qh->totarea;
      for (vertexT* vertex = qh->vertex_list; vertex && vertex->next; vertex = vertex->next) {
        const int id = qh_pointid(qh, vertex->point);
        if (id >= 0 && id < static_cast<int>(subset.size())) out.vertices.push_back(subset[static_cast<size_t>(id)]);
      }
      for (facetT* facet = qh->facet_list; facet && facet->next; facet = facet->next) {
        if (facet->upperdelaunay || !facet->normal) continue;
        out.planes.emplace_back(facet->normal[0], facet->normal[1], facet->normal[2], facet->offset);
      }
      ran = true;
    }
    qh->NOerrexit = True;
    if (QH_TRY_status != 0) ran = false;  // degenerate (e.g. coplanar) input: no 3-D hull
  }
  if (ran) {
    std::sort(out.vertices.begin(), out.vertices.end());
    out.valid = std::isfinite(out.volume) && out.volume > 0 && !out.planes.empty();
    out.from_qhull = true;
    if (out.valid) return out;
  }
  return h;
}


// Quickhull (Barber, Dobkin and Huhdanpaa 1996) over triangles in double precision: the hulls
// of the merge are small (10 to 500 points) and Qhull's set-up cost dominates there (a 100-point
// hull: about 350 us with Qhull, 20 us here). Points within eps of a facet plane count as on it.
// Returns false (the caller falls back to Qhull) when the input is degenerate or the result
// fails its checks (closed triangulated sphere, every vertex under every facet plane).
struct QuickHull {
  struct Face {
    int v[3] = {0, 0, 0};
    int nb[3] = {-1, -1, -1};  // face across edge (v[i], v[(i + 1) % 3])
    Eigen::Vector3d n;
    double d = 0;  // n.x + d = 0 on the plane, < 0 inside
    bool alive = true;
    std::vector<int> outside;
  };
  std::vector<Eigen::Vector3d> p;
  std::vector<Face> faces;
  double eps = 0;

  bool make_plane(Face& f) const {
    const Eigen::Vector3d& a = p[static_cast<size_t>(f.v[0])];
    const Eigen::Vector3d c = (p[static_cast<size_t>(f.v[1])] - a).cross(p[static_cast<size_t>(f.v[2])] - a);
    const double len = c.norm();
    if (!(len > 0)) return false;
    f.n = c / len;
    f.d = -f.n.dot(a);
    return true;
  }
  double dist(const Face& f, int i) const { return f.n.dot(p[static_cast<size_t>(i)]) + f.d; }

  bool run(ConvexHull& out, const std::vector<int>& subset) {
    const int n = static_cast<int>(p.size());
    Eigen::Vector3d lo = p[0], hi = p[0];
    for (const auto& x : p) {
      lo = lo.cwiseMin(x);
      hi = hi.cwiseMax(x);
    }
    const double scale = (hi - lo).norm();
    if (!(scale > 0) || !std::isfinite(scale)) return false;
    // Tolerance above the float rounding of the input coordinates (points sampled on one flat
    // face are coplanar only to ~1e-7 of their magnitude; a smaller eps folds triangles over).
    const double mag = std::max(lo.cwiseAbs().maxCoeff(), hi.cwiseAbs().maxCoeff());
    eps = 1e-5 * scale + 1e-6 * mag;
    // Initial simplex: the farthest pair among the axis extremes, the farthest point from their
    // line, the farthest from their plane.
    int ext[6] = {0, 0, 0, 0, 0, 0};
    for (int i = 0; i < n; ++i)
      for (int d = 0; d < 3; ++d) {
        if (p[static_cast<size_t>(i)][d] < p[static_cast<size_t>(ext[2 * d])][d]) ext[2 * d] = i;
        if (p[static_cast<size_t>(i)][d] > p[static_cast<size_t>(ext[2 * d + 1])][d]) ext[2 * d + 1] = i;
      }
    int i0 = 0, i1 = 0;
    double best = -1;
    for (int a = 0; a < 6; ++a)
      for (int b = a + 1; b < 6; ++b) {
        const double dd = (p[static_cast<size_t>(ext[a])] - p[static_cast<size_t>(ext[b])]).squaredNorm();
        if (dd > best) {
          best = dd;
          i0 = ext[a];
          i1 = ext[b];
        }
      }
    const Eigen::Vector3d u = (p[static_cast<size_t>(i1)] - p[static_cast<size_t>(i0)]).normalized();
    int i2 = -1;
    best = 0;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d w = p[static_cast<size_t>(i)] - p[static_cast<size_t>(i0)];
      const double dd = (w - u * u.dot(w)).norm();
      if (dd > best) {
        best = dd;
        i2 = i;
      }
    }
    if (i2 < 0 || best < 1e-5 * scale) return false;  // (near-)collinear
    const Eigen::Vector3d pn =
        (p[static_cast<size_t>(i1)] - p[static_cast<size_t>(i0)]).cross(p[static_cast<size_t>(i2)] - p[static_cast<size_t>(i0)]).normalized();
    int i3 = -1;
    best = 0;
    for (int i = 0; i < n; ++i) {
      const double dd = std::abs(pn.dot(p[static_cast<size_t>(i)] - p[static_cast<size_t>(i0)]));
      if (dd > best) {
        best = dd;
        i3 = i;
      }
    }
    if (i3 < 0 || best < 1e-5 * scale) return false;  // (near-)coplanar
    const Eigen::Vector3d centre =
        0.25 * (p[static_cast<size_t>(i0)] + p[static_cast<size_t>(i1)] + p[static_cast<size_t>(i2)] + p[static_cast<size_t>(i3)]);
    // Tetrahedron faces, oriented outward; neighbours by shared edge.
    const int tv[4][3] = {{i0, i1, i2}, {i0, i3, i1}, {i1, i3, i2}, {i2, i3, i0}};
    faces.reserve(static_cast<size_t>(8 * n));
    for (const auto& t : tv) {
      Face f;
      f.v[0] = t[0];
      f.v[1] = t[1];
      f.v[2] = t[2];
      if (!make_plane(f)) return false;
      if (f.n.dot(centre) + f.d > 0) {
        std::swap(f.v[1], f.v[2]);
        make_plane(f);
      }
      faces.push_back(std::move(f));
    }
    for (int a = 0; a < 4; ++a)
      for (int e = 0; e < 3; ++e) {
        const int x = faces[static_cast<size_t>(a)].v[e], y = faces[static_cast<size_t>(a)].v[(e + 1) % 3];
        faces[static_cast<size_t>(a)].nb[e] = -1;
        for (int b = 0; b < 4; ++b)
          for (int g = 0; g < 3 && b != a; ++g)
            if (faces[static_cast<size_t>(b)].v[g] == y && faces[static_cast<size_t>(b)].v[(g + 1) % 3] == x)
              faces[static_cast<size_t>(a)].nb[e] = b;
        if (faces[static_cast<size_t>(a)].nb[e] < 0) return false;
      }
    for (int i = 0; i < n; ++i) {
      if (i == i0 || i == i1 || i == i2 || i == i3) continue;
      for (auto& f : faces)
        if (dist(f, i) > eps) {
          f.outside.push_back(i);
          break;
        }
    }
    std::vector<int> stack, visible, new_faces, start_of(static_cast<size_t>(n), -1), end_of(static_cast<size_t>(n), -1);
    std::vector<int> vis;  // stamp of the step that found the face visible
    std::vector<std::pair<int, int>> horizon;  // (visible face, edge index)
    std::vector<int> pending;                  // faces that may have outside points
    for (int f = 0; f < 4; ++f)
      if (!faces[static_cast<size_t>(f)].outside.empty()) pending.push_back(f);
    const int max_steps = 4 * n + 16;
    for (int step = 0;; ++step) {
      if (step > max_steps) return false;
      int f0 = -1;
      while (!pending.empty() && f0 < 0) {
        const int f = pending.back();
        pending.pop_back();
        if (faces[static_cast<size_t>(f)].alive && !faces[static_cast<size_t>(f)].outside.empty()) f0 = f;
      }
      if (f0 < 0) break;
      // Eye point: the farthest outside point of f0.
      int eye = -1;
      double far = -1;
      for (int i : faces[static_cast<size_t>(f0)].outside) {
        const double dd = dist(faces[static_cast<size_t>(f0)], i);
        if (dd > far) {
          far = dd;
          eye = i;
        }
      }
      // Visible faces: connected region around f0, by the sign of the eye's distance (no eps).
      // With an eps here a face the eye is barely above stays, its edge with the new face is
      // reflex, and when the new face is a sliver the reflex angle is large: 12% of the merge's
      // hulls failed the final check and went to Qhull. The eps above decides only which points
      // become eyes.
      vis.resize(faces.size(), -1);
      visible.clear();
      horizon.clear();
      stack.assign(1, f0);
      vis[static_cast<size_t>(f0)] = step;
      while (!stack.empty()) {
        const int f = stack.back();
        stack.pop_back();
        visible.push_back(f);
        for (int e = 0; e < 3; ++e) {
          const int g = faces[static_cast<size_t>(f)].nb[e];
          if (vis[static_cast<size_t>(g)] == step) continue;
          if (dist(faces[static_cast<size_t>(g)], eye) > 0) {
            vis[static_cast<size_t>(g)] = step;
            stack.push_back(g);
          }
        }
      }
      for (int f : visible)
        for (int e = 0; e < 3; ++e)
          if (vis[static_cast<size_t>(faces[static_cast<size_t>(f)].nb[e])] != step) horizon.push_back({f, e});
      // New faces (a, b, eye) over each horizon edge (a, b) of a visible face.
      new_faces.clear();
      for (const auto& [f, e] : horizon) {
        const int a = faces[static_cast<size_t>(f)].v[e], b = faces[static_cast<size_t>(f)].v[(e + 1) % 3];
        if (start_of[static_cast<size_t>(a)] >= 0 || end_of[static_cast<size_t>(b)] >= 0) return false;  // not a simple loop
        Face nf;
        nf.v[0] = a;
        nf.v[1] = b;
        nf.v[2] = eye;
        const int out_face = faces[static_cast<size_t>(f)].nb[e];
        nf.nb[0] = out_face;
        nf.nb[1] = nf.nb[2] = -1;
        if (!make_plane(nf)) return false;
        const int id = static_cast<int>(faces.size());
        Face& of = faces[static_cast<size_t>(out_face)];
        for (int g = 0; g < 3; ++g)
          if (of.v[g] == b && of.v[(g + 1) % 3] == a) of.nb[g] = id;
        faces.push_back(std::move(nf));
        start_of[static_cast<size_t>(a)] = id;
        end_of[static_cast<size_t>(b)] = id;
        new_faces.push_back(id);
      }
      bool ok = true;
      for (int id : new_faces) {
        Face& nf = faces[static_cast<size_t>(id)];
        nf.nb[1] = start_of[static_cast<size_t>(nf.v[1])];  // edge (b, eye) pairs with (eye, b) of the face starting at b
        nf.nb[2] = end_of[static_cast<size_t>(nf.v[0])];    // edge (eye, a) pairs with (a, eye) of the face ending at a
        if (nf.nb[1] < 0 || nf.nb[2] < 0) ok = false;
      }
      for (int id : new_faces) {
        start_of[static_cast<size_t>(faces[static_cast<size_t>(id)].v[0])] = -1;
        end_of[static_cast<size_t>(faces[static_cast<size_t>(id)].v[1])] = -1;
      }
      if (!ok) return false;
      for (int id : new_faces) pending.push_back(id);
      // Outside points of the removed faces go to the first new face they are outside of, or
      // else to a horizon face they are outside of (a point can be outside a face that
      // survives); points outside none are inside the new hull.
      for (int f : visible) faces[static_cast<size_t>(f)].alive = false;
      for (int f : visible) {
        std::vector<int> pts;
        pts.swap(faces[static_cast<size_t>(f)].outside);
        for (int i : pts) {
          if (i == eye) continue;
          int to = -1;
          for (int id : new_faces)
            if (dist(faces[static_cast<size_t>(id)], i) > eps) {
              to = id;
              break;
            }
          // A point above a surviving face is above a horizon face: the faces it is above form
          // a connected region (the hull is convex) that runs from a removed face to that face,
          // so it crosses the horizon. (Checking every face instead: the same 304 LPSB
          // segmentations, 5% slower merge.)
          for (size_t k = 0; to < 0 && k < new_faces.size(); ++k) {
            const int g = faces[static_cast<size_t>(new_faces[k])].nb[0];
            if (dist(faces[static_cast<size_t>(g)], i) > eps) to = g;
          }
          if (to < 0) continue;
          if (faces[static_cast<size_t>(to)].outside.empty()) pending.push_back(to);
          faces[static_cast<size_t>(to)].outside.push_back(i);
        }
      }
    }
    // Result and checks.
    std::vector<char> is_vertex(static_cast<size_t>(n), 0);
    double vol = 0, area = 0;
    int alive = 0;
    for (const auto& f : faces) {
      if (!f.alive) continue;
      ++alive;
      const Eigen::Vector3d& a = p[static_cast<size_t>(f.v[0])];
      const Eigen::Vector3d& b = p[static_cast<size_t>(f.v[1])];
      const Eigen::Vector3d& c = p[static_cast<size_t>(f.v[2])];
      const Eigen::Vector3d cr = (b - a).cross(c - a);
      area += 0.5 * cr.norm();
      vol += (a - centre).dot((b - centre).cross(c - centre)) / 6.0;
      for (int k = 0; k < 3; ++k) {
        is_vertex[static_cast<size_t>(f.v[k])] = 1;
        if (!faces[static_cast<size_t>(f.nb[k])].alive) return false;
      }
    }
    std::vector<int> verts;
    for (int i = 0; i < n; ++i)
      if (is_vertex[static_cast<size_t>(i)]) verts.push_back(i);
    if (alive != 2 * static_cast<int>(verts.size()) - 4) return false;  // Euler: closed triangulated sphere
    const double tol = 10 * eps;
    out.planes.clear();
    out.planes.reserve(static_cast<size_t>(alive));
    // Vertex coordinates as columns padded to a multiple of 4 (with copies of the first).
    const int V4 = (static_cast<int>(verts.size()) + 3) / 4 * 4;
    std::vector<double> cols(static_cast<size_t>(3 * V4));
    for (int k = 0; k < V4; ++k) {
      const Eigen::Vector3d& x = p[static_cast<size_t>(verts[static_cast<size_t>(k < static_cast<int>(verts.size()) ? k : 0)])];
      for (int d = 0; d < 3; ++d) cols[static_cast<size_t>(d * V4 + k)] = x[d];
    }
    for (const auto& f : faces) {
      if (!f.alive) continue;
      // Convexity: every vertex under every facet plane (a local, per-edge test would pass two
      // coplanar triangles folded onto each other).
      if (highest_above(f.n.x(), f.n.y(), f.n.z(), f.d, cols.data(), cols.data() + V4, cols.data() + 2 * V4, V4) > tol)
        return false;
      out.planes.emplace_back(f.n.x(), f.n.y(), f.n.z(), f.d);
    }
    if (!(vol > 0) || !std::isfinite(vol)) return false;
    out.volume = vol;
    out.area = area;
    out.vertices.clear();
    for (int v : verts) out.vertices.push_back(subset[static_cast<size_t>(v)]);
    std::sort(out.vertices.begin(), out.vertices.end());
    out.valid = true;
    return true;
  }
};

}  // namespace

double ConvexHull::mean_depth(const MatX3f& P, const MatX3f* normals, const std::vector<int>& pts) const {
  if (!valid || planes.empty() || pts.empty()) return 0.0;
  const int F = static_cast<int>(planes.size());
  const int F4 = (F + 3) / 4 * 4;
  thread_local std::vector<double> buf;  // 5 columns of F4: a, b, c, d, scratch
  buf.resize(static_cast<size_t>(5 * F4));
  double* a = buf.data();
  double* b = a + F4;
  double* c = b + F4;
  double* d = c + F4;
  double* v = d + F4;
  for (int j = 0; j < F4; ++j) {
    const bool pad = j >= F;
    a[j] = pad ? 0.0 : planes[static_cast<size_t>(j)][0];
    b[j] = pad ? 0.0 : planes[static_cast<size_t>(j)][1];
    c[j] = pad ? 0.0 : planes[static_cast<size_t>(j)][2];
    d[j] = pad ? -std::numeric_limits<double>::infinity() : planes[static_cast<size_t>(j)][3];
  }
  thread_local std::vector<char> is_vertex;
  if (is_vertex.size() < static_cast<size_t>(P.rows())) is_vertex.resize(static_cast<size_t>(P.rows()), 0);
  for (int i : vertices) is_vertex[static_cast<size_t>(i)] = 1;
  double sum = 0;
  for (int i : pts) {
    if (is_vertex[static_cast<size_t>(i)]) continue;
    const int j = nearest_facet(a, b, c, d, F4, P(i, 0), P(i, 1), P(i, 2), v);
    if (j < 0 || !(v[j] > 0)) continue;
    if (normals) {
      const double facing = a[j] * (*normals)(i, 0) + b[j] * (*normals)(i, 1) + c[j] * (*normals)(i, 2);
      if (facing > 0) sum += v[j];
    } else {
      sum += v[j];
    }
  }
  for (int i : vertices) is_vertex[static_cast<size_t>(i)] = 0;
  return sum / static_cast<double>(pts.size());
}

ConvexHull convex_hull(const MatX3f& points, const std::vector<int>& subset) {
  ConvexHull h;
  h.vertices = subset;
  if (subset.size() < 4) return h;
  QuickHull q;
  q.p.reserve(subset.size());
  for (int i : subset) q.p.push_back(points.row(i).transpose().cast<double>());
  for (const auto& x : q.p)
    if (!x.allFinite()) return h;
  ConvexHull out;
  if (q.run(out, subset)) return out;
  return qhull_hull(points, subset);
}

ConvexHull convex_hull_qhull(const MatX3f& points, const std::vector<int>& subset) {
  return qhull_hull(points, subset);
}

}  // namespace inspire
