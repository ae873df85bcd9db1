// Ray casting and closest-point queries against a triangle soup, backed by an Embree 3 BVH.
// Built once per mesh, then queried many times (shape diameter, visibility, gluing).
#pragma once

#include <limits>
#include <memory>
#include <span>

#include "core/mesh.h"

namespace inspire {

// One ray: points origin + t * dir for t in [tnear, tfar]. `dir` need not be unit length;
// every distance t below is in units of |dir| (use unit directions to get lengths).
struct Ray {
  Vec3 origin = Vec3::Zero();
  Vec3 dir = Vec3::UnitZ();
  float tnear = 0.0f;
  float tfar = std::numeric_limits<float>::infinity();
  int ignore_face = -1;  // a face this ray never reports (typically the face it starts on); -1: none
};

// Which hits a query accepts, judged by the hit face's orientation as stored in the mesh
// (normal = (v1 - v0) x (v2 - v0), i.e. counter-clockwise is the front).
enum class FacingFilter {
  kAny,    // every hit
  kBack,   // only hits on a face's back, dot(dir, n) > 0 (a ray leaving a consistently
           // outward-oriented solid); front hits are skipped and the ray goes on
  kFront,  // only hits on a face's front, dot(dir, n) < 0
};

struct RayHit {
  float t = std::numeric_limits<float>::infinity();  // distance along the ray; inf when no hit
  int face = -1;                                      // hit face index into Mesh::F; -1 when no hit
  Vec3 normal = Vec3::Zero();  // unit geometric normal of the hit face as stored (not turned
                               // toward the ray); zero when no hit
  float u = 0.0f, v = 0.0f;    // barycentric coordinates of the hit: p = (1-u-v) v0 + u v1 + v v2
  bool hit() const { return face >= 0; }
};

// Every crossing of a ray with the surface in (tnear, tfar], for inside/outside parity tests.
struct RayCrossings {
  int count = 0;           // distinct faces crossed (each face counted once)
  bool ambiguous = false;  // some crossing lay within a hair of a triangle edge or vertex, where
                           // one geometric crossing may be counted zero, one or two times
};

struct ClosestPoint {
  Vec3 point = Vec3::Zero();                                 // nearest surface point
  float distance = std::numeric_limits<float>::infinity();  // |point - query|; inf when none
  int face = -1;                                             // face it lies on; -1 when none
  bool found() const { return face >= 0; }
};

// How the batched intersect() traces its rays (all give identical hits; only speed differs).
enum class RayBatchMode {
  kAuto,      // the fastest on measurements (see ray_scene.cpp): currently kSingle
  kSingle,    // one rtcIntersect1 per ray
  kStream,    // rtcIntersect1M over the whole batch
  kPacket16,  // rtcIntersect16 over groups of 16 rays
};

struct RaySceneOptions {
  bool robust = false;  // RTC_SCENE_FLAG_ROBUST: no accuracy-reducing shortcuts. Off: on 76 PSB
                        // models it changed no SDF inside decision and no cone ray missed either
                        // way, and it costs 8-15% of the SDF time
  bool compact = false; // RTC_SCENE_FLAG_COMPACT: less memory, slightly slower traversal
};

// An immutable ray-casting scene over one mesh. Owns a copy of the mesh's triangles inside
// Embree (the Mesh may be destroyed afterwards) and shares one process-wide Embree device.
// Thread-safe: every const method may be called concurrently from any number of threads once
// the constructor has returned. Move-only.
class RayScene {
 public:
  // Builds and commits the BVH over mesh.F. Faces with zero area are never hit. An empty mesh
  // gives a scene where nothing is ever hit.
  // Throws InputError when V has NaN/infinite entries or F indexes outside V.
  explicit RayScene(const Mesh& mesh, const RaySceneOptions& options = {});
  ~RayScene();
  RayScene(RayScene&&) noexcept;
  RayScene& operator=(RayScene&&) noexcept;
  RayScene(const RayScene&) = delete;
  RayScene& operator=(const RayScene&) = delete;

  // The first accepted hit of one ray, or a RayHit with face == -1.
  RayHit intersect(const Ray& ray, FacingFilter facing = FacingFilter::kAny) const;

  // Batched form: hits[i] = intersect(rays[i], facing). Precondition: hits.size() >= rays.size().
  // Runs on the calling thread (callers parallelize across batches).
  void intersect(std::span<const Ray> rays, std::span<RayHit> hits, FacingFilter facing = FacingFilter::kAny,
                 RayBatchMode mode = RayBatchMode::kAuto) const;

  // True when the ray hits anything in [tnear, tfar] (any face but ray.ignore_face).
  bool occluded(const Ray& ray) const;

  // Counts every face crossed by the ray in [tnear, tfar] (ray.ignore_face excluded), e.g. to
  // tell inside from outside by parity without trusting face orientation.
  RayCrossings crossings(const Ray& ray) const;

  // The nearest point of the surface to p within max_distance (found() false when none).
  ClosestPoint closest_point(const Vec3& p,
                             float max_distance = std::numeric_limits<float>::infinity()) const;

  int num_faces() const;
  // F by 3 unit normals of the faces as stored (zero rows for degenerate faces).
  const MatX3f& face_normals() const;
  // Bounding box of the vertices referenced by faces (lo > hi when the mesh has no faces).
  Vec3 bbox_min() const;
  Vec3 bbox_max() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace inspire
