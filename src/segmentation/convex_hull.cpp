#include "segmentation/convex_hull.h"

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace inspire {

namespace {

// Qhull reports errors to a FILE*; they are expected (flat clusters) and handled, so send them
// nowhere. Opened once, never closed; stdio locks make concurrent writes safe.
FILE* null_file() {
  static FILE* f = std::fopen("/dev/null", "w");
  return f;
}

bool run_qhull(const std::vector<coordT>& pts, const std::vector<int>& subset, const char* cmd, ConvexHull& out) {
  qhT qh_storage;
  qhT* qh = &qh_storage;
  FILE* err = null_file();
  qh_zero(qh, err);
  std::vector<coordT> buf(pts);  // qhull may permute/joggle its input
  const int code = qh_new_qhull(qh, 3, static_cast<int>(subset.size()), buf.data(), False, const_cast<char*>(cmd),
                                nullptr, err);
  bool ok = false;
  if (code == 0) {
    qh_getarea(qh, qh->facet_list);
    out.volume = qh->totvol;
    out.area = qh->totarea;
    out.vertices.clear();
    out.planes.clear();
    vertexT* vertex;
    FORALLvertices {
      const int id = qh_pointid(qh, vertex->point);
      if (id >= 0 && id < static_cast<int>(subset.size())) out.vertices.push_back(subset[static_cast<size_t>(id)]);
    }
    facetT* facet;
    FORALLfacets {
      if (facet->upperdelaunay) continue;
      out.planes.emplace_back(facet->normal[0], facet->normal[1], facet->normal[2], facet->offset);
    }
    std::sort(out.vertices.begin(), out.vertices.end());
    ok = std::isfinite(out.volume) && out.volume > 0 && !out.planes.empty();
  }
  qh_freeqhull(qh, !qh_ALL);
  int curlong = 0, totlong = 0;
  qh_memfreeshort(qh, &curlong, &totlong);
  return ok;
}

}  // namespace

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

ConvexHull convex_hull(const MatX3f& points, const std::vector<int>& subset) {
  ConvexHull h;
  h.vertices = subset;
  if (subset.size() < 4) return h;
  std::vector<coordT> pts;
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
  if (!((hi - lo).maxCoeff() > 0)) return h;  // all points coincide
  ConvexHull out;
  // Qt: triangulated output; on a flat or otherwise degenerate set Qhull fails: not valid.
  if (run_qhull(pts, subset, "qhull Qt", out)) {
    out.valid = true;
    return out;
  }
  return h;
}

}  // namespace inspire
