// Off-screen rendering of meshes to RGBA8 images through OSMesa (Mesa's software GL), so a
// person or a test can look at a result without a display: `inspire render`, segment
// pictures, and the suggestion contact sheets (suggested parts in red on their source model
// drawn faintly or as a wireframe).
//
// Legacy fixed-function GL, orthographic cameras, flat shading (one normal per triangle from
// its vertex order) lit by a headlight with two-sided lighting, so polygon soups with
// inconsistent orientation light the same from either side. No multisampling.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "render/png_writer.h"

namespace inspire {

// Thrown when the off-screen GL context cannot be created or used (not an input problem).
class RenderError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One mesh to draw. The mesh is borrowed, not owned: it must outlive the render call.
struct RenderItem {
  const Mesh* mesh = nullptr;          // required; its V (N by 3) and F (F by 3)
  std::vector<int> faces;              // empty = all faces, else the subset of face indices to draw
  std::vector<Vec3> face_colors;       // empty, or one RGB in [0, 1] per face of the mesh (F
                                       // entries, indexed by face id; overrides `color`)
  Vec3 color = Vec3(0.75f, 0.75f, 0.75f);  // RGB in [0, 1] of every face when face_colors is empty
  float alpha = 1.0f;                  // opacity in (0, 1]; < 1 is blended, drawn after every
                                       // opaque item, without depth writes and behind coplanar
                                       // opaque faces (a faint context for a highlighted part)
  bool wireframe = false;              // draw the triangle edges only (unlit, in the face
                                       // colours), not filled faces
  bool edges = false;                  // filled faces plus an edge overlay in edge_color
  Vec3 edge_color = Vec3(0.15f, 0.15f, 0.15f);  // RGB in [0, 1] of the edge overlay
  Eigen::Matrix4f transform = Eigen::Matrix4f::Identity();  // model to world, applied to V
                                                            // (affine; used for framing too)
};

// A camera direction around the framed items. The camera sits at azimuth `azimuth_deg`
// around the up axis (0 = on the front axis, 90 = on the right axis) and elevation
// `elevation_deg` above the horizontal plane (90 = looking straight down), looking at the
// centre of the items.
struct ViewAngle {
  float azimuth_deg = 0.0f;
  float elevation_deg = 0.0f;
  std::string label;  // caption drawn in the view's top-left corner when label_views is set
};

// The default views, in grid order: 3/4 (azimuth 35, elevation 25), front (0, 0),
// side (90, 0), top (0, 90).
std::vector<ViewAngle> default_views();

struct RenderOptions {
  int width = 512;                           // pixels of ONE view; 1 .. 4096
  int height = 512;                          // pixels of ONE view; 1 .. 4096
  std::vector<ViewAngle> views = default_views();  // at least one
  int columns = 0;                           // views per grid row; 0 = ceil(sqrt(views))
  Vec3 background = Vec3(1, 1, 1);           // RGB in [0, 1]; the output is opaque
  int up_axis = 1;                           // world up: 0 = +X, 1 = +Y, 2 = +Z. Front axis
                                             // (camera of azimuth 0) is +Z for up X or Y, -Y for up Z
  float margin = 0.06f;                      // fraction of each half-extent left empty around
                                             // the items' projection in each view
  bool lighting = true;                      // false = unlit, the exact item colours (picking, tests)
  float ambient = 0.30f;                     // ambient light level in [0, 1]
  float diffuse = 0.70f;                     // headlight diffuse level in [0, 1]
  float specular = 0.12f;                    // headlight specular level in [0, 1] (white highlights)
  bool label_views = false;                  // draw each view's label in its top-left corner
  float line_width = 1.0f;                   // pixels, for wireframes and edge overlays
};

// Renders every view of the items and tiles them row-major into one image of
// columns * width by rows * height pixels (unused grid cells are background). Each view's
// orthographic camera frames the items tightly: the extent of all item vertices (after
// `transform`, non-finite ones ignored) projected onto that view, plus `margin`, is fitted
// to the view keeping the aspect ratio; so views may differ in scale. An empty item list,
// or items without faces, give a background image of the full size.
// Throws InputError for a null mesh, an out-of-range face or vertex index, face_colors of the
// wrong size, alpha outside (0, 1], or bad options (size, no views, up_axis); RenderError when
// OSMesa fails. Faces with a non-finite vertex are skipped.
// One-shot: creates and destroys a GL context per call (tens of milliseconds); use
// OffscreenRenderer to render many pictures.
Image render_views(const std::vector<RenderItem>& items, const RenderOptions& options = {});

// A build-once, render-many off-screen renderer owning one OSMesa context (RGBA, 24-bit depth)
// and its colour buffer. NOT thread-safe: an OSMesa context is current on one thread at a
// time, so use one OffscreenRenderer per thread (separate renderers on separate threads run
// concurrently). Each call makes the context current on the calling thread and releases it
// before returning, so a renderer may move between threads between calls. Owns the context;
// not copyable, movable.
class OffscreenRenderer {
 public:
  // Creates the context. Throws RenderError (with the reason) when OSMesa cannot.
  OffscreenRenderer();
  ~OffscreenRenderer();
  OffscreenRenderer(OffscreenRenderer&&) noexcept;
  OffscreenRenderer& operator=(OffscreenRenderer&&) noexcept;
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  // All views tiled in a grid; see render_views above for the contract.
  Image render(const std::vector<RenderItem>& items, const RenderOptions& options = {});

  // One view, width by height of `options` (options.views and columns are ignored; the
  // label, if any, is drawn when options.label_views is set).
  Image render_view(const std::vector<RenderItem>& items, const ViewAngle& view,
                    const RenderOptions& options = {});

  // The GL renderer string of the context (e.g. "llvmpipe (LLVM 15.0.6, 256 bits)").
  std::string gl_renderer() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace inspire
