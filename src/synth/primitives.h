// Parametric closed triangle meshes and affine transforms, the building blocks of the
// synthetic part-based model library (synth/generator.h).
//
// Every make_* function returns a closed, edge-manifold, consistently outward-oriented
// triangle mesh (positive signed volume) with no zero-area faces, centred as documented, in
// arbitrary length units. Vertices along seams are shared, so each primitive is one watertight
// piece. The returned Mesh has a single node (its primitive name) and face_node all 0.
// Tessellation parameters are clamped to sane minimums; non-positive or non-finite sizes
// throw InputError naming the primitive and the parameter.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace inspire::synth {

using Vec2 = Eigen::Vector2f;

// Affine map x -> L * x + t. A value type.
struct Affine {
  Eigen::Matrix3f L = Eigen::Matrix3f::Identity();  // linear part
  Vec3 t = Vec3::Zero();                             // translation

  Vec3 apply(const Vec3& x) const { return L * x + t; }
  // Composition: (a * b).apply(x) == a.apply(b.apply(x)).
  Affine operator*(const Affine& o) const;

  static Affine translation(const Vec3& t);
  static Affine scaling(const Vec3& s);
  static Affine scaling(float s) { return scaling(Vec3(s, s, s)); }
  // Rotation by `radians` about `axis` (need not be unit, must be non-zero), right-handed.
  static Affine rotation(const Vec3& axis, float radians);
};

// Returns `mesh` with every vertex mapped by `a`. When det(a.L) < 0 (a reflection) the
// winding of every face is reversed so the result stays outward-facing.
Mesh transformed(const Mesh& mesh, const Affine& a);

// Reflection across the plane x = 0 (x -> -x), winding reversed: the left-hand copy of a part.
Mesh mirrored_x(const Mesh& mesh);

// Appends `src` to `dst` (a soup of both). dst's nodes/face_node are extended with src's.
void append(Mesh& dst, const Mesh& src);

// Signed volume enclosed by a closed triangle mesh (sum of signed tetrahedra to the origin);
// positive when faces are wound counter-clockwise seen from outside.
double signed_volume(const Mesh& mesh);

// Total surface area.
double surface_area(const Mesh& mesh);

// True when every directed edge (a, b) of every face is matched by exactly one opposite edge
// (b, a) of another face: closed, edge-manifold and consistently oriented.
bool is_closed_oriented(const Mesh& mesh);

// Box of size `size` (full extents, x y z) centred at the origin. Each side is split into a
// grid so no edge is longer than about `max_edge` (at least 1 and at most 64 cells per side).
Mesh make_box(const Vec3& size, float max_edge);

// Superellipsoid |x/a|^p + |y/b|^p + |z/c|^p = 1 with half extents `half` = (a, b, c),
// built by projecting a subdivided cube (`segments` cells per cube edge) onto the surface.
// p = 2 gives an ellipsoid, larger p a rounded box (p >= 1.2 is enforced).
Mesh make_superellipsoid(const Vec3& half, float exponent, int segments);

// Ellipsoid with semi-axes `radii` centred at the origin: an icosphere with `subdiv`
// subdivisions (20 * 4^subdiv faces), scaled per axis.
Mesh make_ellipsoid(const Vec3& radii, int subdiv);

// Frustum (truncated cone) along +y from y = 0 (radius r_bottom) to y = height (radius
// r_top), with flat caps triangulated as concentric rings. r_top = r_bottom is a cylinder;
// either radius may be small but both must be > 0. `segments` around (>= 3); rings along
// the side are chosen so quads are roughly square.
Mesh make_frustum(float r_bottom, float r_top, float height, int segments);
inline Mesh make_cylinder(float radius, float height, int segments) {
  return make_frustum(radius, radius, height, segments);
}

// Capsule along +y: a cylinder of `radius` from y = 0 to y = length with hemispherical ends
// (total height length + 2 * radius, centred on the cylinder's axis at x = z = 0).
Mesh make_capsule(float radius, float length, int segments);

// Torus around the y axis, major radius R (centre to tube centre), minor radius r < R.
Mesh make_torus(float major_radius, float minor_radius, int major_segments, int minor_segments);

// Surface of revolution about the y axis of `profile`, points (radius, y).
// Open profile (closed_loop = false): the endpoints should lie on the axis (radius 0): they
// become poles; an endpoint off the axis is closed by a flat concentric cap.
// Closed loop (closed_loop = true): every radius must be > 0; gives a torus-like ring (e.g. a
// thin lamp shade or a tyre). Long profile segments are split to about the ring spacing.
// The profile must not cross itself or the axis. Orientation is fixed by the enclosed
// volume, so the profile may be given in either direction. Rings are spaced about as far
// apart as the points around the widest ring, with at most about 64 rings in all.
Mesh make_lathe(const std::vector<Vec2>& profile, int segments, bool closed_loop = false);

// How make_loft closes its ends.
enum class LoftCaps {
  kConcentric,  // rings shrinking to the centroid: for round-ish sections (star-shaped)
  kStrip,       // zig-zag strip from ring point 0: for thin convex sections such as airfoils
                // (point 0 at the trailing edge pairs the upper and lower surfaces)
};

// Loft through closed cross-section rings (each ring the same number M >= 3 of points, in
// order around the section, all rings wound the same way), capped at both ends by flat caps.
// Orientation is fixed by the enclosed volume.
Mesh make_loft(const std::vector<std::vector<Vec3>>& rings, LoftCaps caps = LoftCaps::kConcentric);

struct TubeOptions {
  int segments = 24;        // points around each cross-section ring
  bool round_caps = false;  // hemispherical caps (organic limbs) instead of flat ones
  float aspect = 1.0f;      // cross-section is an ellipse: radius * (1, aspect) in (normal, binormal)
  Vec3 up = Vec3::UnitX();  // direction of the first ring's normal axis (projected off the tangent)
};

// Tube swept along the polyline `path` (>= 2 points, consecutive points distinct) with
// radius radii[i] at path[i] (radii.size() == path.size(), all > 0), using parallel-transport
// frames. The path should bend gently relative to the radius (no self-intersection).
Mesh make_tube(const std::vector<Vec3>& path, const std::vector<float>& radii,
               const TubeOptions& options = {});

// Symmetric airfoil section (NACA 00xx thickness law) with unit chord: about `points` (>= 8,
// rounded down to even) samples around the section as (chord position in [0, 1] from the
// leading edge, thickness offset). Point 0 is the sharp trailing edge (1, 0); then the upper
// surface to the leading edge (0, 0) and the lower surface back. Convex; `thickness` is the
// maximum thickness / chord ratio.
std::vector<Vec2> airfoil_section(float thickness, int points);

// Points of a cubic Bezier curve with control points p0..p3, `n` >= 2 samples including ends.
std::vector<Vec3> bezier(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3, int n);

}  // namespace inspire::synth
