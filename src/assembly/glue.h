// Gluing of a placed part to the query (paper section 4.2): every part vertex within a threshold
// distance of the query surface is displaced toward its closest point there, the displacement
// falls off with distance, and the displacement field is regularized by convolving it with a
// Bartlett (triangle) filter over the part's neighbourhoods (vertices in full contact keep
// their own displacement so they reach the surface; the filter shapes the transition). Parts that do not touch the shape
// are left alone; a displacement that would turn faces over is scaled back, so the part is never
// turned inside out.
#pragma once

#include <memory>

#include "core/mesh.h"

namespace inspire {

struct GlueOptions {
  float threshold = 0.03f;   // vertices closer than this share of the query's bounding-box
                             // diagonal to the query surface are glued
  float full_share = 0.5f;   // within full_share * threshold they move all the way; beyond, the
                             // weight falls smoothly (cubic) to 0 at the threshold
  float filter_radius = 0.02f;  // Bartlett filter radius, share of the query diagonal (0: off)
  int passes = 3;            // displace, recompute closest points, displace again
  float max_flip_share = 0.0f;  // faces allowed to turn over (share); beyond, displacement is
                             // scaled back
};

struct GlueResult {
  Mesh part;                 // the glued part (same faces and vertex order as the input)
  bool touching = false;     // some vertex was within the threshold
  int moved_vertices = 0;    // vertices displaced by more than 1e-6 of the diagonal
  float gap_before = 0;      // largest distance to the query of the contact vertices, before
  float gap_after = 0;       // ... and after (query units); contact vertices are those within
                             // full_share * threshold of the query before gluing
  float max_displacement = 0;  // query units
  int flipped_faces = 0;     // faces whose orientation turned over (0 unless allowed)
  double seconds = 0;
};

// A query surface prepared once (closest-point BVH), then used to glue many parts.
// Owns its BVH (geometry/ray_scene); immutable after construction, glue() is safe from several
// threads at once.
class GlueTarget {
 public:
  // Throws InputError when the query has no faces or bad coordinates.
  explicit GlueTarget(const Mesh& query);
  ~GlueTarget();
  GlueTarget(GlueTarget&&) noexcept;
  GlueTarget& operator=(GlueTarget&&) noexcept;

  // Glues `part` (query units). Throws InputError for a part with no faces.
  GlueResult glue(const Mesh& part, const GlueOptions& options = {}) const;
  float diagonal() const;
  // Distance from p to the query surface (inf when farther than max_distance).
  float distance(const Vec3& p, float max_distance) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One-shot convenience.
GlueResult glue_part(const Mesh& part, const Mesh& query, const GlueOptions& options = {});

}  // namespace inspire
