#include "render/offscreen_renderer.h"

// libOSMesa exports the GL 1.5 buffer-object entry points directly.
#define GL_GLEXT_PROTOTYPES
#include <GL/osmesa.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "core/error.h"

namespace inspire {

std::vector<ViewAngle> default_views() {
  return {{35.0f, 25.0f, "3/4"}, {0.0f, 0.0f, "front"}, {90.0f, 0.0f, "side"}, {0.0f, 90.0f, "top"}};
}

namespace {

constexpr int kMaxSide = 4096;
constexpr float kDegree = 3.14159265358979f / 180.0f;

// Triangles of one item flattened for glDrawArrays: 3 vertices per face, each with a
// world-space position, the face normal and an RGBA colour. Uploaded once per render call
// into one vertex buffer object shared by all views (client-side arrays would be copied by
// Mesa on every draw, which dominated the time for large meshes).
struct Batch {
  std::vector<float> pos;         // 9 per face
  std::vector<float> nrm;         // 9 per face
  std::vector<std::uint8_t> col;  // 12 per face
  GLuint vbo = 0;                 // pos, then nrm, then col; 0 = not uploaded
  bool wireframe = false;
  bool edges = false;
  bool transparent = false;
  Vec3 edge_color;
  float alpha = 1.0f;
  GLsizei vertex_count() const { return static_cast<GLsizei>(pos.size() / 3); }
};

std::string item_name(size_t i) { return "render item " + std::to_string(i); }

std::vector<Batch> prepare(const std::vector<RenderItem>& items) {
  std::vector<Batch> batches;
  batches.reserve(items.size());
  for (size_t i = 0; i < items.size(); ++i) {
    const RenderItem& it = items[i];
    if (!it.mesh) throw InputError(item_name(i) + ": null mesh");
    const Mesh& m = *it.mesh;
    const int nv = m.num_vertices(), nf = m.num_faces();
    if (!(it.alpha > 0.0f && it.alpha <= 1.0f))
      throw InputError(item_name(i) + ": alpha " + std::to_string(it.alpha) + " outside (0, 1]");
    if (!it.face_colors.empty() && static_cast<int>(it.face_colors.size()) != nf)
      throw InputError(item_name(i) + ": " + std::to_string(it.face_colors.size()) + " face colours for " +
                       std::to_string(nf) + " faces");
    if (!it.transform.allFinite()) throw InputError(item_name(i) + ": non-finite transform");
    for (int f : it.faces)
      if (f < 0 || f >= nf)
        throw InputError(item_name(i) + ": face index " + std::to_string(f) + " outside [0, " + std::to_string(nf) + ")");

    // Vertices to world space once.
    MatX3f W(nv, 3);
    for (int v = 0; v < nv; ++v) {
      const Eigen::Vector4f h = it.transform * Eigen::Vector4f(m.V(v, 0), m.V(v, 1), m.V(v, 2), 1.0f);
      W.row(v) = (h.head<3>() / h.w()).transpose();
    }

    Batch b;
    b.wireframe = it.wireframe;
    b.edges = it.edges && !it.wireframe;
    b.alpha = it.alpha;
    b.transparent = it.alpha < 1.0f;
    b.edge_color = it.edge_color;
    const size_t count = it.faces.empty() ? static_cast<size_t>(nf) : it.faces.size();
    b.pos.reserve(9 * count);
    b.nrm.reserve(9 * count);
    b.col.reserve(12 * count);
    for (size_t k = 0; k < count; ++k) {
      const int f = it.faces.empty() ? static_cast<int>(k) : it.faces[k];
      Vec3 p[3];
      bool finite = true;
      for (int c = 0; c < 3; ++c) {
        const int v = m.F(f, c);
        if (v < 0 || v >= nv)
          throw InputError(item_name(i) + ": face " + std::to_string(f) + " has vertex index " + std::to_string(v) +
                           " outside [0, " + std::to_string(nv) + ")");
        p[c] = W.row(v).transpose();
        finite = finite && p[c].allFinite();
      }
      if (!finite) continue;  // documented: faces with a non-finite vertex are skipped
      Vec3 n = (p[1] - p[0]).cross(p[2] - p[0]);
      const float len = n.norm();
      n = len > 0.0f ? Vec3(n / len) : Vec3(0, 0, 1);
      const Vec3 rgb = it.face_colors.empty() ? it.color : it.face_colors[static_cast<size_t>(f)];
      const std::uint8_t rgba[4] = {to_byte(rgb.x()), to_byte(rgb.y()), to_byte(rgb.z()), to_byte(it.alpha)};
      for (int c = 0; c < 3; ++c) {
        for (int d = 0; d < 3; ++d) {
          b.pos.push_back(p[c][d]);
          b.nrm.push_back(n[d]);
        }
        b.col.insert(b.col.end(), rgba, rgba + 4);
      }
    }
    batches.push_back(std::move(b));
  }
  return batches;
}

void check_options(const RenderOptions& o, bool need_views) {
  if (o.width < 1 || o.width > kMaxSide || o.height < 1 || o.height > kMaxSide)
    throw InputError("render options: view size " + std::to_string(o.width) + " by " + std::to_string(o.height) +
                     " outside 1 .. " + std::to_string(kMaxSide));
  if (need_views && o.views.empty()) throw InputError("render options: no views");
  if (o.columns < 0) throw InputError("render options: negative columns " + std::to_string(o.columns));
  if (o.up_axis < 0 || o.up_axis > 2)
    throw InputError("render options: up_axis " + std::to_string(o.up_axis) + " is not 0 (x), 1 (y) or 2 (z)");
  if (!(o.margin >= 0.0f && o.margin < 0.9f))
    throw InputError("render options: margin " + std::to_string(o.margin) + " outside [0, 0.9)");
  if (!(o.line_width > 0.0f && o.line_width <= 16.0f))
    throw InputError("render options: line_width " + std::to_string(o.line_width) + " outside (0, 16]");
  for (const ViewAngle& v : o.views)
    if (!std::isfinite(v.azimuth_deg) || !std::isfinite(v.elevation_deg))
      throw InputError("render options: non-finite view angle '" + v.label + "'");
}

// Rows: the camera's right, up and back (towards the viewer) axes in world coordinates.
Eigen::Matrix3f camera_rotation(const ViewAngle& view, int up_axis) {
  // World frame: columns right, up, front for the chosen up axis.
  Eigen::Matrix3f frame;
  Vec3 up = Vec3::Zero(), front;
  up[up_axis] = 1.0f;
  front = up_axis == 2 ? Vec3(0, -1, 0) : Vec3(0, 0, 1);
  frame.col(0) = up.cross(front);
  frame.col(1) = up;
  frame.col(2) = front;
  const float az = view.azimuth_deg * kDegree;
  const float el = view.elevation_deg * kDegree;
  // The camera direction and its derivative in elevation, which stays well defined straight
  // above or below (the top view has the front of the object at the bottom of the picture).
  const Vec3 back(std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az));
  const Vec3 cam_up(-std::sin(el) * std::sin(az), std::cos(el), -std::sin(el) * std::cos(az));
  const Vec3 right = cam_up.cross(back);
  Eigen::Matrix3f r;
  r.row(0) = (frame * right).transpose();
  r.row(1) = (frame * cam_up).transpose();
  r.row(2) = (frame * back).transpose();
  return r;
}

// Byte offset into the bound vertex buffer, as the legacy pointer calls want it.
const void* offset(size_t bytes) { return reinterpret_cast<const void*>(bytes); }

// Uploads every batch into its own vertex buffer (context current); RAII deletes them.
struct Uploaded {
  std::vector<Batch>& batches;
  explicit Uploaded(std::vector<Batch>& b) : batches(b) {
    for (Batch& x : batches) {
      if (x.vertex_count() == 0) continue;
      const size_t np = x.pos.size() * sizeof(float), nc = x.col.size();
      glGenBuffers(1, &x.vbo);
      glBindBuffer(GL_ARRAY_BUFFER, x.vbo);
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(2 * np + nc), nullptr, GL_STATIC_DRAW);
      glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(np), x.pos.data());
      glBufferSubData(GL_ARRAY_BUFFER, static_cast<GLintptr>(np), static_cast<GLsizeiptr>(np), x.nrm.data());
      glBufferSubData(GL_ARRAY_BUFFER, static_cast<GLintptr>(2 * np), static_cast<GLsizeiptr>(nc), x.col.data());
    }
    glBindBuffer(GL_ARRAY_BUFFER, 0);
  }
  ~Uploaded() {
    for (Batch& x : batches)
      if (x.vbo) {
        glDeleteBuffers(1, &x.vbo);
        x.vbo = 0;
      }
  }
};

void draw_batch(const Batch& b, bool use_colors, bool use_normals) {
  const size_t np = b.pos.size() * sizeof(float);
  glBindBuffer(GL_ARRAY_BUFFER, b.vbo);
  glVertexPointer(3, GL_FLOAT, 0, offset(0));
  if (use_normals) {
    glEnableClientState(GL_NORMAL_ARRAY);
    glNormalPointer(GL_FLOAT, 0, offset(np));
  } else {
    glDisableClientState(GL_NORMAL_ARRAY);
  }
  if (use_colors) {
    glEnableClientState(GL_COLOR_ARRAY);
    glColorPointer(4, GL_UNSIGNED_BYTE, 0, offset(2 * np));
  } else {
    glDisableClientState(GL_COLOR_ARRAY);
  }
  glDrawArrays(GL_TRIANGLES, 0, b.vertex_count());
  glBindBuffer(GL_ARRAY_BUFFER, 0);
}

}  // namespace

struct OffscreenRenderer::Impl {
  OSMesaContext ctx = nullptr;
  std::vector<GLubyte> buffer;
  int buf_w = 0, buf_h = 0;

  ~Impl() {
    if (!ctx) return;
    release();
    OSMesaDestroyContext(ctx);
  }

  // Unbinds the context from the calling thread if it is current there. Done after every
  // render, so a renderer can be handed to another thread (or destroyed there) between calls
  // and leaves no context current behind it.
  void release() {
    if (OSMesaGetCurrentContext() == ctx) OSMesaMakeCurrent(nullptr, nullptr, GL_UNSIGNED_BYTE, 0, 0);
  }

  void make_current(int w, int h) {
    if (w != buf_w || h != buf_h) {
      buffer.assign(static_cast<size_t>(w) * h * 4, 0);
      buf_w = w;
      buf_h = h;
    }
    if (!OSMesaMakeCurrent(ctx, buffer.data(), GL_UNSIGNED_BYTE, w, h))
      throw RenderError("OSMesa: cannot make the context current on a " + std::to_string(w) + " by " +
                        std::to_string(h) + " RGBA buffer");
    OSMesaPixelStore(OSMESA_Y_UP, 1);  // row 0 of `buffer` is the bottom row, as in GL
  }

  // Renders one view of uploaded batches; the context must be current on a w by h buffer.
  Image draw(const std::vector<Batch>& batches, const ViewAngle& view, const RenderOptions& o);
  // Makes the context current, uploads the batches, renders every view, releases.
  std::vector<Image> draw_all(std::vector<Batch>& batches, const std::vector<ViewAngle>& views,
                              const RenderOptions& o);
};

Image OffscreenRenderer::Impl::draw(const std::vector<Batch>& batches, const ViewAngle& view,
                                    const RenderOptions& o) {
  const int w = o.width, h = o.height;
  glViewport(0, 0, w, h);
  glClearColor(o.background.x(), o.background.y(), o.background.z(), 1.0f);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);

  // Frame: extents of every drawn vertex in camera coordinates.
  const Eigen::Matrix3f R = camera_rotation(view, o.up_axis);
  const float inf = std::numeric_limits<float>::infinity();
  Vec3 lo(inf, inf, inf), hi(-inf, -inf, -inf);
  for (const Batch& b : batches)
    for (size_t k = 0; k + 2 < b.pos.size(); k += 3) {
      const Vec3 e = R * Vec3(b.pos[k], b.pos[k + 1], b.pos[k + 2]);
      lo = lo.cwiseMin(e);
      hi = hi.cwiseMax(e);
    }
  const bool anything = lo.x() <= hi.x();
  if (anything) {
    const float aspect = static_cast<float>(w) / static_cast<float>(h);
    const Vec3 c = 0.5f * (lo + hi);
    float hh = std::max(0.5f * (hi.y() - lo.y()), 0.5f * (hi.x() - lo.x()) / aspect);
    if (!(hh > 1e-12f * (1.0f + c.norm()))) hh = 1.0f;  // a single point or a degenerate sliver
    hh /= (1.0f - o.margin);
    const float hw = hh * aspect;
    const float pad = 0.05f * std::max(hi.z() - lo.z(), hh) + 1e-6f;
    const float l = c.x() - hw, r = c.x() + hw, bt = c.y() - hh, t = c.y() + hh;
    const float n = -hi.z() - pad, f = -lo.z() + pad;  // eye looks down -z from the origin
    Eigen::Matrix4f P = Eigen::Matrix4f::Identity();
    P(0, 0) = 2.0f / (r - l);
    P(0, 3) = -(r + l) / (r - l);
    P(1, 1) = 2.0f / (t - bt);
    P(1, 3) = -(t + bt) / (t - bt);
    P(2, 2) = -2.0f / (f - n);
    P(2, 3) = -(f + n) / (f - n);
    Eigen::Matrix4f M = Eigen::Matrix4f::Identity();
    M.topLeftCorner<3, 3>() = R;

    glMatrixMode(GL_PROJECTION);
    glLoadMatrixf(P.data());  // Eigen's default column-major storage is GL's
    glMatrixMode(GL_MODELVIEW);
    glLoadIdentity();

    // Headlight: a directional light fixed to the camera, slightly up and to the left of the
    // view direction so faces seen head-on and the ones beside them differ in shade.
    const GLfloat light_dir[4] = {-0.35f, 0.45f, 1.0f, 0.0f};
    const GLfloat zero[4] = {0, 0, 0, 1};
    const GLfloat amb[4] = {o.ambient, o.ambient, o.ambient, 1};
    const GLfloat dif[4] = {o.diffuse, o.diffuse, o.diffuse, 1};
    const GLfloat spe[4] = {o.specular, o.specular, o.specular, 1};
    const GLfloat white[4] = {1, 1, 1, 1};
    glLightfv(GL_LIGHT0, GL_POSITION, light_dir);
    glLightfv(GL_LIGHT0, GL_AMBIENT, zero);
    glLightfv(GL_LIGHT0, GL_DIFFUSE, dif);
    glLightfv(GL_LIGHT0, GL_SPECULAR, spe);
    glLightModelfv(GL_LIGHT_MODEL_AMBIENT, amb);
    // Polygon soups have inconsistent orientation: light back faces with the flipped normal.
    glLightModeli(GL_LIGHT_MODEL_TWO_SIDE, GL_TRUE);
    glEnable(GL_LIGHT0);
    glColorMaterial(GL_FRONT_AND_BACK, GL_AMBIENT_AND_DIFFUSE);
    glEnable(GL_COLOR_MATERIAL);
    glMaterialfv(GL_FRONT_AND_BACK, GL_SPECULAR, white);
    glMaterialf(GL_FRONT_AND_BACK, GL_SHININESS, 32.0f);
    glLoadMatrixf(M.data());

    glShadeModel(GL_FLAT);
    glDisable(GL_CULL_FACE);
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LEQUAL);
    glLineWidth(o.line_width);
    glEnableClientState(GL_VERTEX_ARRAY);

    auto fill_pass = [&](bool transparent) {
      if (o.lighting) glEnable(GL_LIGHTING); else glDisable(GL_LIGHTING);
      glPolygonMode(GL_FRONT_AND_BACK, GL_FILL);
      glEnable(GL_POLYGON_OFFSET_FILL);
      // Fills sit behind their own edge lines; transparent fills also behind coplanar opaque
      // fills, so a highlighted part drawn over its faint source model is not tinted.
      glPolygonOffset(transparent ? 2.0f : 1.0f, transparent ? 2.0f : 1.0f);
      for (const Batch& b : batches)
        if (b.transparent == transparent && !b.wireframe && b.vertex_count() > 0) draw_batch(b, true, true);
      glDisable(GL_POLYGON_OFFSET_FILL);
    };
    auto line_pass = [&](bool transparent) {
      glDisable(GL_LIGHTING);
      glPolygonMode(GL_FRONT_AND_BACK, GL_LINE);
      for (const Batch& b : batches) {
        if (b.transparent != transparent || b.vertex_count() == 0) continue;
        if (b.wireframe) {
          draw_batch(b, true, false);
        } else if (b.edges) {
          glColor4f(b.edge_color.x(), b.edge_color.y(), b.edge_color.z(), b.alpha);
          draw_batch(b, false, false);
        }
      }
      glPolygonMode(GL_FRONT_AND_BACK, GL_FILL);
    };

    glDisable(GL_BLEND);
    glDepthMask(GL_TRUE);
    fill_pass(false);
    line_pass(false);
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    glDepthMask(GL_FALSE);
    fill_pass(true);
    line_pass(true);
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
    glDisableClientState(GL_VERTEX_ARRAY);
    glDisableClientState(GL_NORMAL_ARRAY);
    glDisableClientState(GL_COLOR_ARRAY);
  }
  glFinish();
  const GLenum err = glGetError();
  if (err != GL_NO_ERROR) throw RenderError("OSMesa: GL error " + std::to_string(err) + " while rendering");

  Image img;
  img.width = w;
  img.height = h;
  img.rgba.resize(static_cast<size_t>(w) * h * 4);
  for (int y = 0; y < h; ++y) {
    const GLubyte* src = buffer.data() + static_cast<size_t>(h - 1 - y) * w * 4;
    std::copy(src, src + static_cast<size_t>(w) * 4, img.pixel(0, y));
  }
  for (size_t k = 3; k < img.rgba.size(); k += 4) img.rgba[k] = 255;  // opaque output

  if (o.label_views && !view.label.empty()) {
    const int scale = std::max(1, std::min(w, h) / 256);
    const Vec3 ink = o.background.mean() > 0.5f ? Vec3(0, 0, 0) : Vec3(1, 1, 1);
    draw_text(img, 3 * scale, 3 * scale, view.label, ink, scale);
  }
  return img;
}

std::vector<Image> OffscreenRenderer::Impl::draw_all(std::vector<Batch>& batches, const std::vector<ViewAngle>& views,
                                                    const RenderOptions& o) {
  make_current(o.width, o.height);
  struct Release {
    Impl* self;
    ~Release() { self->release(); }
  } release_on_exit{this};
  Uploaded uploaded(batches);
  std::vector<Image> out;
  out.reserve(views.size());
  for (const ViewAngle& v : views) out.push_back(draw(batches, v, o));
  return out;
}

OffscreenRenderer::OffscreenRenderer() : impl_(std::make_unique<Impl>()) {
  impl_->ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
  if (!impl_->ctx)
    throw RenderError("OSMesa: cannot create an RGBA off-screen context with a 24-bit depth buffer "
                      "(is Mesa's software rasterizer, libOSMesa, usable here?)");
}

OffscreenRenderer::~OffscreenRenderer() = default;
OffscreenRenderer::OffscreenRenderer(OffscreenRenderer&&) noexcept = default;
OffscreenRenderer& OffscreenRenderer::operator=(OffscreenRenderer&&) noexcept = default;

Image OffscreenRenderer::render_view(const std::vector<RenderItem>& items, const ViewAngle& view,
                                     const RenderOptions& options) {
  if (!impl_) throw RenderError("OffscreenRenderer: used after move");
  check_options(options, false);
  std::vector<Batch> batches = prepare(items);
  return std::move(impl_->draw_all(batches, {view}, options).front());
}

Image OffscreenRenderer::render(const std::vector<RenderItem>& items, const RenderOptions& options) {
  if (!impl_) throw RenderError("OffscreenRenderer: used after move");
  check_options(options, true);
  std::vector<Batch> batches = prepare(items);
  const std::vector<Image> tiles = impl_->draw_all(batches, options.views, options);
  TileOptions t;
  t.columns = options.columns;
  t.padding = 0;
  t.background = options.background;
  return tile_images(tiles, t);
}

std::string OffscreenRenderer::gl_renderer() const {
  if (!impl_) return "";
  impl_->make_current(1, 1);
  const GLubyte* s = glGetString(GL_RENDERER);
  std::string name = s ? reinterpret_cast<const char*>(s) : "";
  impl_->release();
  return name;
}

Image render_views(const std::vector<RenderItem>& items, const RenderOptions& options) {
  check_options(options, true);
  OffscreenRenderer r;
  return r.render(items, options);
}

}  // namespace inspire
