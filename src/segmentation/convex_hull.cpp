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

ConvexHull convex_hull(const MatX3f& points, const std::vector<int>& subset) {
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
    if (out.valid) return out;
  }
  return h;
}

}  // namespace inspire
