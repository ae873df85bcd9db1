#include "assembly/glue.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include "core/error.h"
#include "geometry/knn.h"
#include "geometry/ray_scene.h"

namespace inspire {

struct GlueTarget::Impl {
  RayScene scene;
  float diag = 0;
  explicit Impl(const Mesh& q) : scene(q) {}
};

namespace {

Mesh checked(const Mesh& query) {
  if (query.num_faces() == 0) throw InputError("glue: the query has no faces");
  if (!query.V.allFinite()) throw InputError("glue: the query has NaN or infinite coordinates");
  return query;
}

Vec3 face_normal(const Mesh& m, Eigen::Index f) {
  const Vec3 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
  return (b - a).cross(c - a);
}

double signed_volume(const Mesh& m) {
  double v = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)).cast<double>(), b = m.V.row(m.F(f, 1)).cast<double>(),
                          c = m.V.row(m.F(f, 2)).cast<double>();
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

}  // namespace

GlueTarget::GlueTarget(const Mesh& query) : impl_(std::make_unique<Impl>(checked(query))) {
  const Vec3 lo = impl_->scene.bbox_min(), hi = impl_->scene.bbox_max();
  impl_->diag = (hi - lo).norm();
}
GlueTarget::~GlueTarget() = default;
GlueTarget::GlueTarget(GlueTarget&&) noexcept = default;
GlueTarget& GlueTarget::operator=(GlueTarget&&) noexcept = default;

float GlueTarget::diagonal() const { return impl_->diag; }

float GlueTarget::distance(const Vec3& p, float max_distance) const {
  const ClosestPoint cp = impl_->scene.closest_point(p, max_distance);
  return cp.found() ? cp.distance : std::numeric_limits<float>::infinity();
}

namespace {

// Falloff of the pull: full weight up to `full`, then a cubic to 0 at `thr`.
struct Falloff {
  float full, thr;
  float operator()(float d) const {
    if (d <= full) return 1.0f;
    if (d >= thr) return 0.0f;
    const float t = (d - full) / std::max(thr - full, 1e-20f);
    return (1 - t) * (1 - t) * (1 + 2 * t);
  }
};

// Per-vertex displacement state of a gluing pass.
struct Field {
  std::vector<Vec3> disp;
  std::vector<char> active, pinned;  // has a displacement; in full contact (keeps its own)
  std::vector<int> touched;          // the active vertices
  explicit Field(int nv)
      : disp(static_cast<std::size_t>(nv), Vec3::Zero()), active(static_cast<std::size_t>(nv), 0),
        pinned(static_cast<std::size_t>(nv), 0) {}
  void clear() {
    for (int i : touched) {
      disp[static_cast<std::size_t>(i)].setZero();
      active[static_cast<std::size_t>(i)] = 0;
      pinned[static_cast<std::size_t>(i)] = 0;
    }
    touched.clear();
  }
};

// Raw displacement of the vertices that were near the query toward their closest query points
// (after the first pass, weighted by no more than their first distance).
void pull_toward(const RayScene& scene, const MatX3f& V, const std::vector<int>& near, const std::vector<float>& d0,
                 const Falloff& weight, int pass, Field& field) {
  for (int i : near) {
    const ClosestPoint cp = scene.closest_point(V.row(i).transpose(), weight.thr);
    if (!cp.found()) continue;
    const float w = weight(pass == 0 ? cp.distance : std::min(cp.distance, d0[static_cast<std::size_t>(i)]));
    if (w <= 0) continue;
    field.pinned[static_cast<std::size_t>(i)] = w >= 1.0f;
    field.disp[static_cast<std::size_t>(i)] = w * (cp.point - V.row(i).transpose());
    if (!field.active[static_cast<std::size_t>(i)]) {
      field.active[static_cast<std::size_t>(i)] = 1;
      field.touched.push_back(i);
    }
  }
}

// Bartlett (triangle) filter of the field over each vertex's neighbourhood in the part's
// original positions `start` (weights 1 - r / radius); radius 0: the raw field.
std::vector<std::pair<int, Vec3>> bartlett_filter(const KnnIndex& vindex, const MatX3f& start, const Field& field, float radius) {
  std::vector<std::pair<int, Vec3>> smoothed;
  if (radius <= 0) {
    for (int i : field.touched) smoothed.emplace_back(i, field.disp[static_cast<std::size_t>(i)]);
    return smoothed;
  }
  std::vector<char> seen(field.disp.size(), 0);
  std::vector<int> affected;
  for (int j : field.touched)
    for (const KnnHit& h : vindex.radius(start.row(j).data(), radius, false))
      if (!seen[static_cast<std::size_t>(h.index)]) {
        seen[static_cast<std::size_t>(h.index)] = 1;
        affected.push_back(h.index);
      }
  for (int i : affected) {
    Vec3 num = Vec3::Zero();
    float den = 0;
    for (const KnnHit& h : vindex.radius(start.row(i).data(), radius, false)) {
      const float w = 1.0f - std::sqrt(h.dist2) / radius;
      den += w;
      if (field.active[static_cast<std::size_t>(h.index)]) num += w * field.disp[static_cast<std::size_t>(h.index)];
    }
    // Vertices in full contact keep their own displacement (they must reach the surface);
    // the filter shapes the transition around them.
    if (field.active[static_cast<std::size_t>(i)] && field.pinned[static_cast<std::size_t>(i)])
      smoothed.emplace_back(i, field.disp[static_cast<std::size_t>(i)]);
    else
      smoothed.emplace_back(i, den > 0 ? Vec3(num / den) : Vec3::Zero());
  }
  return smoothed;
}

// Moves `part` by the smoothed field, halving it while more than `allowed` faces would turn over
// (against the normals n0) or the volume would change sign (vol0). Returns the faces flipped, or
// -1 (part unchanged) when even a twentieth of the move does either.
int apply_without_flips(Mesh& part, const std::vector<std::pair<int, Vec3>>& smoothed, const std::vector<Vec3>& n0, double vol0,
                        int allowed) {
  const MatX3f before = part.V;
  for (float alpha = 1.0f; alpha > 0.05f; alpha *= 0.5f) {
    part.V = before;
    for (const auto& [i, dv] : smoothed) part.V.row(i) += alpha * dv.transpose();
    int flipped = 0;
    for (Eigen::Index f = 0; f < part.F.rows(); ++f)
      if (face_normal(part, f).dot(n0[static_cast<std::size_t>(f)]) < 0) ++flipped;
    const double vol = signed_volume(part);
    const bool volume_ok = std::abs(vol0) < 1e-12 || vol * vol0 > 0;
    if (flipped <= allowed && volume_ok) return flipped;
  }
  part.V = before;
  return -1;
}

}  // namespace

// Pulls the part's vertices near the query onto it, smoothing the pull over the part so it bends
// instead of tearing, in passes, never turning faces over (glue.h).
GlueResult GlueTarget::glue(const Mesh& part, const GlueOptions& o) const {
  const auto t0 = std::chrono::steady_clock::now();
  if (part.num_faces() == 0 || part.num_vertices() == 0) throw InputError("glue: the part has no faces");
  if (!part.V.allFinite()) throw InputError("glue: the part has NaN or infinite coordinates");
  if (part.F.minCoeff() < 0 || part.F.maxCoeff() >= part.num_vertices())
    throw InputError("glue: a face of the part indexes a vertex that does not exist");
  GlueResult res;
  res.part = part;
  const float thr = o.threshold * impl_->diag;
  const Falloff weight{o.full_share * thr, thr};
  const int nv = part.num_vertices();
  MatX3f& V = res.part.V;
  const auto seconds = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

  // Vertices within the threshold of the query before gluing, and those in contact.
  std::vector<float> d0(static_cast<std::size_t>(nv), std::numeric_limits<float>::infinity());
  std::vector<int> near, contact;
  for (int i = 0; i < nv; ++i) {
    const ClosestPoint cp = impl_->scene.closest_point(V.row(i).transpose(), thr);
    if (cp.found() && cp.distance <= thr) {
      d0[static_cast<std::size_t>(i)] = cp.distance;
      near.push_back(i);
    }
  }
  for (int i : near)
    if (d0[static_cast<std::size_t>(i)] <= weight.full) contact.push_back(i);
  for (int i : contact) res.gap_before = std::max(res.gap_before, d0[static_cast<std::size_t>(i)]);
  res.touching = !near.empty();
  if (!res.touching) {
    res.seconds = seconds();
    return res;
  }

  const KnnIndex vindex(part.V);
  const double vol0 = signed_volume(part);
  std::vector<Vec3> n0(static_cast<std::size_t>(part.num_faces()));
  for (Eigen::Index f = 0; f < part.F.rows(); ++f) n0[static_cast<std::size_t>(f)] = face_normal(part, f);
  const int allowed = static_cast<int>(o.max_flip_share * static_cast<float>(part.num_faces()));
  Field field(nv);
  for (int pass = 0; pass < std::max(1, o.passes); ++pass) {
    field.clear();
    pull_toward(impl_->scene, V, near, d0, weight, pass, field);
    const auto smoothed = bartlett_filter(vindex, part.V, field, o.filter_radius * impl_->diag);
    const int flipped = apply_without_flips(res.part, smoothed, n0, vol0, allowed);
    if (flipped < 0) break;
    res.flipped_faces = flipped;
  }
  // Report.
  const float eps = 1e-6f * impl_->diag;
  for (int i = 0; i < nv; ++i) {
    const float m = (V.row(i) - part.V.row(i)).norm();
    res.max_displacement = std::max(res.max_displacement, m);
    if (m > eps) ++res.moved_vertices;
  }
  for (int i : contact) {
    const ClosestPoint cp = impl_->scene.closest_point(V.row(i).transpose(), 2 * thr);
    res.gap_after = std::max(res.gap_after, cp.found() ? cp.distance : 2 * thr);
  }
  res.seconds = seconds();
  return res;
}

GlueResult glue_part(const Mesh& part, const Mesh& query, const GlueOptions& options) {
  return GlueTarget(query).glue(part, options);
}

}  // namespace inspire
