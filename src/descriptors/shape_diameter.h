// Shape diameter function (SDF) at surface samples: the local thickness of the shape, measured
// by a cone of rays shot inward from each sample (Shapira, Shamir and Cohen-Or, "Consistent
// mesh partitioning and skeletonisation using the shape diameter function", Visual Computer
// 2008), as used by Chaudhuri and Koltun 2010 (section 3.1) for the D3 signature and the
// segmentation: "the values are normalized to [0, 1] by dividing by the shape's diameter".
//
// Polygon soups are the normal case, so which side of a sample is "inside" is not read off the
// stored face orientation: it is decided per sample by the parity of surface crossings of a
// few rays shot to both sides (a point just inside a closed surface sees an odd number of
// crossings towards infinity, a point just outside an even number), which does not depend on
// how any face is oriented. See compute_shape_diameter for the whole procedure.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "geometry/ray_scene.h"

namespace inspire {

// What samples.sdf is divided by.
enum class SdfNormalization {
  kDiameter,             // the shape's diameter, the largest distance between two mesh vertices
                         // (paper), as mesh_diameter finds it (within 0.1%). Rotation invariant;
                         // every chord is <= it, so sdf <= 1 (clamped).
  kBoundingBoxDiagonal,  // the diagonal of the mesh's axis-aligned bounding box (>= diameter).
  kLogMinMax,            // Shapira 2008: x = (raw - min) / (max - min) over this shape's samples,
                         // then log(alpha * x + 1) / log(alpha + 1). Per-shape relative: loses
                         // absolute thickness, spreads the values over [0, 1].
};

// Which ray hit counts as the far wall.
enum class SdfHitRule {
  kAuto,             // kFirstBackFacing when the stored orientation agrees with the parity test
                     // on at least `trusted_orientation` of the samples (a consistently oriented
                     // mesh, either way round), else kFirstHit
  kFirstHit,         // the first surface hit, whatever its orientation (soup-safe)
  kFirstBackFacing,  // Shapira: the first hit through whose back the ray leaves the solid,
                     // dot(ray dir, outward normal of the hit face) > 0, with "outward" the stored
                     // normal times the mesh's global orientation sign; front hits (interior
                     // parts seen from outside) are passed through
};

struct ShapeDiameterOptions {
  float cone_angle_deg = 120.0f;  // full apex angle of the cone of rays (Shapira 2008; paper)
  int rays = 30;                  // rays per cone (Shapira 2008: about 30)
  int parity_rays = 3;            // at most this many rays per side vote on inside/outside by
                                  // parity (the cone's innermost directions; a second and third
                                  // only when the first pair is not a clean odd/even split);
                                  // 0: no vote, both cones are always shot (slower; see
                                  // docs/experiments/descriptors.md#sdf-parity-rays)
  bool reject_outliers = true;    // keep only rays within one standard deviation of the median
                                  // ray length (Shapira 2008)
  float origin_offset = 1e-4f;    // hits closer than this times the bounding-box diagonal to the
                                  // sample are ignored (self hits, coincident duplicate faces)
  SdfHitRule hit_rule = SdfHitRule::kAuto;   // which hit is the far wall
  float trusted_orientation = 0.95f;         // kAuto: agreement needed to trust orientation
  float min_hit_fraction = 0.25f;  // when fewer of the inward cone's rays hit, the other side's
                                   // cone is shot too and the side with more hits wins (open meshes)
  SdfNormalization normalization = SdfNormalization::kDiameter;  // what samples.sdf is divided by
  float log_alpha = 4.0f;          // kLogMinMax: Shapira's alpha
  int smooth_neighbors = 0;        // > 0: bilateral smoothing of raw values over this many nearest
                                   // samples (Shapira smooths on the mesh); 0: off (paper).
                                   // Measured: docs/experiments/descriptors.md#sdf-smoothing
  float smooth_range = 0.25f;      // smoothing: SDF-difference sigma, relative to the sample's value
  bool orient_normals = false;     // true: flip rows of samples.N so they point outward where the
                                   // inside was found (spin images want consistent normals)
  RayBatchMode batch_mode = RayBatchMode::kAuto;  // how each cone is traced (speed only)
  bool parallel = true;            // spread samples over TBB worker threads
};

struct ShapeDiameterResult {
  std::vector<float> raw;  // N raw shape diameters in mesh units (>= 0, finite), after filling
                           // and smoothing; samples.sdf = normalized raw
  std::vector<signed char> inward;  // N: -1 the inside lies along -normal (stored normal points
                                    // outward), +1 along +normal, 0 no ray hit on either side
  float normalizer = 1.0f;          // the length raw was divided by (mesh units; for kLogMinMax
                                    // the range max - min of raw)
  int filled = 0;       // samples with no hit on either side; raw taken from the nearest valid
                        // samples (0 when there are none)
  int undecided = 0;    // samples whose parity vote tied; the side with more hits was used
  int flipped = 0;      // samples whose stored normal pointed inward
  float orientation_agreement = 0.0f;  // share of decided samples whose stored normal points outward
  bool orientation_trusted = false;    // the facing test (kFirstBackFacing) was used
};

// Computes the SDF at every sample. Reentrant: concurrent calls on different SampleSets may share
// one mesh and scene. Uses TBB worker threads when options.parallel.
// Inputs: mesh (any soup; the one `scene` was built from), scene = RayScene(mesh), samples with
//   P (N by 3, on the surface), N (N by 3 unit stored face normals, either orientation) and
//   face (N face ids), e.g. from sample_surface.
// Output: samples.sdf (N values in [0, 1], never NaN); returns raw values and diagnostics.
// Per sample:
//  1. Inside: parity_rays rays towards each side count the surface crossings; odd on one side
//     and even on the other says the first side is inside. Rays grazing an edge don't vote.
//  2. A cone of `rays` rays (golden-angle spiral, uniform in solid angle, half-angle
//     cone_angle_deg / 2) around the inward axis; each ray's length is the distance to its hit
//     (see SdfHitRule), rays that escape are dropped. Weak or tied votes shoot both cones and
//     take the side with more hits (then the shorter value).
//  3. Lengths more than one standard deviation from their median are rejected; the rest are
//     averaged with weights 1 / (angle to the axis) (Shapira 2008).
//  On a sphere of diameter D every ray at angle t has length D cos t, so the raw value is
//  shape_diameter_sphere_factor(options) * D (about 0.75 D for the defaults), not D.
// Throws InputError when samples' arrays disagree in length, a face id is out of range, a sample
// position is not finite, the scene has another face count than the mesh, or options are invalid
// (cone angle outside (0, 180), rays < 1, parity_rays < 0).
ShapeDiameterResult compute_shape_diameter(const Mesh& mesh, const RayScene& scene, SampleSet& samples,
                                           const ShapeDiameterOptions& options = {});

// Convenience: builds the RayScene of `mesh` and runs the above.
ShapeDiameterResult compute_shape_diameter(const Mesh& mesh, SampleSet& samples,
                                           const ShapeDiameterOptions& options = {});

// One ray of the cone in the cone's own frame (axis = +z).
struct SdfConeRay {
  Vec3 dir;      // unit direction
  float angle;   // angle to the axis, radians
  float weight;  // 1 / angle
};

// The cone's rays, innermost first (the first parity_rays of them vote on the inside).
std::vector<SdfConeRay> shape_diameter_cone(const ShapeDiameterOptions& options = {});

// The raw SDF this estimator returns on an ideal sphere, as a fraction of its diameter
// (rays of length D cos(angle), outlier rejection and weights as in compute_shape_diameter).
float shape_diameter_sphere_factor(const ShapeDiameterOptions& options = {});

// The largest distance between two vertices referenced by mesh.F, found from the extreme
// vertices along 64 directions and refined by double-normal iteration; a lower bound within
// about 0.1% of the exact value on typical shapes. 0 for an empty mesh.
float mesh_diameter(const Mesh& mesh);

}  // namespace inspire
