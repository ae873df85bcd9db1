#include "geometry/ray_scene.h"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/error.h"

namespace inspire {
namespace {

constexpr unsigned kNoFace = RTC_INVALID_GEOMETRY_ID;
// A crossing whose smallest barycentric coordinate is below this lies on an edge or vertex.
constexpr float kEdgeBarycentric = 1e-5f;

thread_local std::string g_embree_error;

void embree_error(void*, RTCError code, const char* message) {
  g_embree_error = "Embree error " + std::to_string(static_cast<int>(code)) + ": " + (message ? message : "");
}

// One Embree device for the whole process, created on first use; every scene holds a
// reference, so the device outlives the last scene.
std::shared_ptr<RTCDeviceTy> shared_device() {
  static std::mutex mu;
  static std::shared_ptr<RTCDeviceTy> device;
  std::lock_guard<std::mutex> lock(mu);
  if (!device) {
    RTCDevice d = rtcNewDevice("verbose=0");
    if (!d) throw std::runtime_error("RayScene: cannot create an Embree device (error " +
                                     std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
    rtcSetDeviceErrorFunction(d, embree_error, nullptr);
    device = std::shared_ptr<RTCDeviceTy>(d, [](RTCDevice x) { rtcReleaseDevice(x); });
  }
  return device;
}

// Nearest point to p on triangle abc, by the Voronoi region of p (vertex, edge or face).
Vec3 closest_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3 bp = p - b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const Vec3 cp = p - c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0 && d1 - d3 > 0) return a + (d1 / (d1 - d3)) * ab;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0 && d2 - d6 > 0) return a + (d2 / (d2 - d6)) * ac;
  const float va = d3 * d6 - d5 * d4;
  const float e1 = d4 - d3, e2 = d5 - d6;
  if (va <= 0 && e1 >= 0 && e2 >= 0 && e1 + e2 > 0) return b + (e1 / (e1 + e2)) * (c - b);
  const float sum = va + vb + vc;
  if (sum > 0 && std::isfinite(sum)) return a + ab * (vb / sum) + ac * (vc / sum);
  // Degenerate (collinear) triangle that fell through every region test: nearest vertex.
  const float da = (p - a).squaredNorm(), db = (p - b).squaredNorm(), dc = (p - c).squaredNorm();
  return da <= db && da <= dc ? a : (db <= dc ? b : c);
}

// Everything a query needs; RayScene::Impl adds ownership.
struct SceneData {
  RTCScene scene = nullptr;
  MatX3f V;  // copies kept for closest-point queries
  MatX3i F;
  MatX3f normals;
  Vec3 lo = Vec3::Constant(std::numeric_limits<float>::infinity());
  Vec3 hi = Vec3::Constant(-std::numeric_limits<float>::infinity());
};


// Our intersection context: Embree passes the RTCIntersectContext pointer to the filter, and
// it is the first member, so the filter can reach the rest.
struct QueryContext {
  RTCIntersectContext ctx;
  const SceneData* impl = nullptr;
  FacingFilter facing = FacingFilter::kAny;
  RayCrossings* crossings = nullptr;  // non-null: count every hit and reject it
  static constexpr int kSeen = 64;
  unsigned seen[kSeen];
  int num_seen = 0;
};

void context_filter(const RTCFilterFunctionNArguments* args) {
  auto* q = reinterpret_cast<QueryContext*>(args->context);
  const unsigned N = args->N;
  for (unsigned i = 0; i < N; ++i) {
    if (args->valid[i] == 0) continue;
    const unsigned prim = RTCHitN_primID(args->hit, N, i);
    if (prim == RTCRayN_id(args->ray, N, i)) {
      args->valid[i] = 0;
      continue;
    }
    if (q->facing != FacingFilter::kAny) {
      // Embree's unnormalized geometric normal is (v1 - v0) x (v2 - v0), the stored orientation
      // (checked by ray_scene_test); reading it avoids a random fetch from our normal table.
      const float s = RTCRayN_dir_x(args->ray, N, i) * RTCHitN_Ng_x(args->hit, N, i) +
                      RTCRayN_dir_y(args->ray, N, i) * RTCHitN_Ng_y(args->hit, N, i) +
                      RTCRayN_dir_z(args->ray, N, i) * RTCHitN_Ng_z(args->hit, N, i);
      if (q->facing == FacingFilter::kBack ? !(s > 0) : !(s < 0)) {
        args->valid[i] = 0;
        continue;
      }
    }
    if (q->crossings) {
      args->valid[i] = 0;  // keep traversing: we want every crossing
      bool dup = false;
      for (int k = 0; k < q->num_seen; ++k) dup |= q->seen[k] == prim;
      if (dup) continue;  // the same face reported twice (split BVH references)
      if (q->num_seen < QueryContext::kSeen) q->seen[q->num_seen++] = prim;
      ++q->crossings->count;
      const float u = RTCHitN_u(args->hit, N, i), v = RTCHitN_v(args->hit, N, i);
      if (std::min({u, v, 1.0f - u - v}) < kEdgeBarycentric) q->crossings->ambiguous = true;
    }
  }
}

void init_context(QueryContext& q, const SceneData* impl, FacingFilter facing, bool need_filter) {
  rtcInitIntersectContext(&q.ctx);
  q.impl = impl;
  q.facing = facing;
  q.ctx.filter = need_filter || facing != FacingFilter::kAny ? context_filter : nullptr;
}

void fill_ray(RTCRayHit& rh, const Ray& r) {
  rh.ray.org_x = r.origin.x();
  rh.ray.org_y = r.origin.y();
  rh.ray.org_z = r.origin.z();
  rh.ray.tnear = r.tnear;
  rh.ray.dir_x = r.dir.x();
  rh.ray.dir_y = r.dir.y();
  rh.ray.dir_z = r.dir.z();
  rh.ray.time = 0.0f;
  rh.ray.tfar = r.tfar;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.id = r.ignore_face >= 0 ? static_cast<unsigned>(r.ignore_face) : kNoFace;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
}

RayHit to_hit(float tfar, unsigned geom, unsigned prim, float u, float v, float nx, float ny, float nz) {
  RayHit h;
  if (geom == RTC_INVALID_GEOMETRY_ID) return h;
  h.t = tfar;
  h.face = static_cast<int>(prim);
  h.normal = Vec3(nx, ny, nz).normalized();  // Embree's Ng: (v1 - v0) x (v2 - v0)
  h.u = u;
  h.v = v;
  return h;
}

}  // namespace

struct RayScene::Impl : SceneData {
  std::shared_ptr<RTCDeviceTy> device;  // declared after nothing that needs it; released last
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
  }
};

RayScene::RayScene(const Mesh& mesh, const RaySceneOptions& options) : impl_(std::make_unique<Impl>()) {
  const Eigen::Index nv = mesh.V.rows(), nf = mesh.F.rows();
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const int i = mesh.F(f, k);
      if (i < 0 || i >= nv)
        throw InputError("mesh: face " + std::to_string(f) + " refers to vertex " + std::to_string(i) +
                         " but the mesh has " + std::to_string(nv) + " vertices");
      if (!mesh.V.row(i).allFinite())
        throw InputError("mesh: vertex " + std::to_string(i) + " has a NaN or infinite coordinate");
    }
  Impl& m = *impl_;
  m.V = mesh.V;
  m.F = mesh.F;
  m.normals.resize(nf, 3);
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Vec3 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    const Vec3 n = (b - a).cross(c - a);
    const float len = n.norm();
    m.normals.row(f) = (len > 0 ? Vec3(n / len) : Vec3(Vec3::Zero())).transpose();
    m.lo = m.lo.cwiseMin(a).cwiseMin(b).cwiseMin(c);
    m.hi = m.hi.cwiseMax(a).cwiseMax(b).cwiseMax(c);
  }

  m.device = shared_device();
  RTCDevice dev = m.device.get();
  g_embree_error.clear();
  m.scene = rtcNewScene(dev);
  int flags = RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION;
  if (options.robust) flags |= RTC_SCENE_FLAG_ROBUST;
  if (options.compact) flags |= RTC_SCENE_FLAG_COMPACT;
  rtcSetSceneFlags(m.scene, static_cast<RTCSceneFlags>(flags));
  rtcSetSceneBuildQuality(m.scene, RTC_BUILD_QUALITY_MEDIUM);
  if (nf > 0) {
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), static_cast<size_t>(nv)));
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(unsigned), static_cast<size_t>(nf)));
    if (!vb || !ib) {
      rtcReleaseGeometry(g);
      throw std::runtime_error("RayScene: Embree could not allocate buffers: " + g_embree_error);
    }
    // Unreferenced vertices may hold anything; Embree only reads referenced ones, but keep
    // the buffer finite.
    for (Eigen::Index i = 0; i < nv; ++i)
      for (int k = 0; k < 3; ++k) {
        const float x = mesh.V(i, k);
        vb[3 * i + k] = std::isfinite(x) ? x : 0.0f;
      }
    for (Eigen::Index f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) ib[3 * f + k] = static_cast<unsigned>(mesh.F(f, k));
    rtcCommitGeometry(g);
    rtcAttachGeometry(m.scene, g);
    rtcReleaseGeometry(g);
  }
  rtcCommitScene(m.scene);
  if (rtcGetDeviceError(dev) != RTC_ERROR_NONE || !g_embree_error.empty())
    throw std::runtime_error("RayScene: building the BVH failed: " + g_embree_error);
}

RayScene::~RayScene() = default;
RayScene::RayScene(RayScene&&) noexcept = default;
RayScene& RayScene::operator=(RayScene&&) noexcept = default;

int RayScene::num_faces() const { return static_cast<int>(impl_->F.rows()); }
const MatX3f& RayScene::face_normals() const { return impl_->normals; }
Vec3 RayScene::bbox_min() const { return impl_->lo; }
Vec3 RayScene::bbox_max() const { return impl_->hi; }

RayHit RayScene::intersect(const Ray& ray, FacingFilter facing) const {
  QueryContext q;
  init_context(q, impl_.get(), facing, ray.ignore_face >= 0);
  RTCRayHit rh;
  fill_ray(rh, ray);
  rtcIntersect1(impl_->scene, &q.ctx, &rh);
  return to_hit(rh.ray.tfar, rh.hit.geomID, rh.hit.primID, rh.hit.u, rh.hit.v, rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
}

void RayScene::intersect(std::span<const Ray> rays, std::span<RayHit> hits, FacingFilter facing,
                         RayBatchMode mode) const {
  const size_t n = std::min(rays.size(), hits.size());
  bool need_filter = false;
  for (size_t i = 0; i < n; ++i) need_filter |= rays[i].ignore_face >= 0;
  QueryContext q;
  init_context(q, impl_.get(), facing, need_filter);
  // Measured (AMD EPYC VM, Embree 3.13.5 running its AVX-512 kernels, one core; full SDF of 3000
  // samples x 30-ray cones, batches of 30, min of 9 interleaved runs on 5 PSB models of 11-55k
  // faces): kSingle, kStream and kPacket16 are within +-6% of each other, with no consistent
  // winner, so kAuto takes the simplest, kSingle.
  if (mode == RayBatchMode::kAuto) mode = RayBatchMode::kSingle;
  if (mode == RayBatchMode::kSingle) {
    RTCRayHit rh;
    for (size_t i = 0; i < n; ++i) {
      fill_ray(rh, rays[i]);
      rtcIntersect1(impl_->scene, &q.ctx, &rh);
      hits[i] = to_hit(rh.ray.tfar, rh.hit.geomID, rh.hit.primID, rh.hit.u, rh.hit.v, rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
    }
  } else if (mode == RayBatchMode::kStream) {
    thread_local std::vector<RTCRayHit> buf;
    buf.resize(n);
    for (size_t i = 0; i < n; ++i) fill_ray(buf[i], rays[i]);
    rtcIntersect1M(impl_->scene, &q.ctx, buf.data(), static_cast<unsigned>(n), sizeof(RTCRayHit));
    for (size_t i = 0; i < n; ++i)
      hits[i] = to_hit(buf[i].ray.tfar, buf[i].hit.geomID, buf[i].hit.primID, buf[i].hit.u, buf[i].hit.v, buf[i].hit.Ng_x,
                       buf[i].hit.Ng_y, buf[i].hit.Ng_z);
  } else {
    RTCRayHit16 p;
    alignas(64) int valid[16];
    for (size_t base = 0; base < n; base += 16) {
      const size_t m = std::min<size_t>(16, n - base);
      for (size_t j = 0; j < 16; ++j) {
        const Ray& r = rays[base + std::min(j, m - 1)];
        valid[j] = j < m ? -1 : 0;
        p.ray.org_x[j] = r.origin.x();
        p.ray.org_y[j] = r.origin.y();
        p.ray.org_z[j] = r.origin.z();
        p.ray.tnear[j] = r.tnear;
        p.ray.dir_x[j] = r.dir.x();
        p.ray.dir_y[j] = r.dir.y();
        p.ray.dir_z[j] = r.dir.z();
        p.ray.time[j] = 0.0f;
        p.ray.tfar[j] = r.tfar;
        p.ray.mask[j] = 0xFFFFFFFFu;
        p.ray.id[j] = r.ignore_face >= 0 ? static_cast<unsigned>(r.ignore_face) : kNoFace;
        p.ray.flags[j] = 0;
        p.hit.geomID[j] = RTC_INVALID_GEOMETRY_ID;
        p.hit.primID[j] = RTC_INVALID_GEOMETRY_ID;
        p.hit.instID[0][j] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, impl_->scene, &q.ctx, &p);
      for (size_t j = 0; j < m; ++j)
        hits[base + j] = to_hit(p.ray.tfar[j], p.hit.geomID[j], p.hit.primID[j], p.hit.u[j], p.hit.v[j], p.hit.Ng_x[j],
                                 p.hit.Ng_y[j], p.hit.Ng_z[j]);
    }
  }
}

bool RayScene::occluded(const Ray& ray) const {
  QueryContext q;
  init_context(q, impl_.get(), FacingFilter::kAny, ray.ignore_face >= 0);
  RTCRayHit rh;
  fill_ray(rh, ray);
  rtcOccluded1(impl_->scene, &q.ctx, &rh.ray);
  return rh.ray.tfar < 0;  // Embree sets tfar to -inf on occlusion
}

RayCrossings RayScene::crossings(const Ray& ray) const {
  RayCrossings c;
  QueryContext q;
  init_context(q, impl_.get(), FacingFilter::kAny, true);
  q.crossings = &c;
  RTCRayHit rh;
  fill_ray(rh, ray);
  rtcIntersect1(impl_->scene, &q.ctx, &rh);
  return c;
}

namespace {
struct PointQueryData {
  const SceneData* impl;
  ClosestPoint* best;
};

bool point_query_callback(RTCPointQueryFunctionArguments* args) {
  auto* d = static_cast<PointQueryData*>(args->userPtr);
  const SceneData& m = *d->impl;
  const int f = static_cast<int>(args->primID);
  const Vec3 p(args->query->x, args->query->y, args->query->z);
  const Vec3 c = closest_on_triangle(p, m.V.row(m.F(f, 0)), m.V.row(m.F(f, 1)), m.V.row(m.F(f, 2)));
  const float dist = (c - p).norm();
  if (dist < args->query->radius || (d->best->face < 0 && dist <= args->query->radius)) {
    args->query->radius = dist;
    d->best->point = c;
    d->best->distance = dist;
    d->best->face = f;
    return true;
  }
  return false;
}
}  // namespace

ClosestPoint RayScene::closest_point(const Vec3& p, float max_distance) const {
  ClosestPoint best;
  if (impl_->F.rows() == 0 || !p.allFinite() || !(max_distance >= 0)) return best;
  RTCPointQuery query;
  query.x = p.x();
  query.y = p.y();
  query.z = p.z();
  query.time = 0.0f;
  query.radius = max_distance;
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  PointQueryData data{impl_.get(), &best};
  rtcPointQuery(impl_->scene, &query, &ctx, point_query_callback, &data);
  return best;
}

}  // namespace inspire
