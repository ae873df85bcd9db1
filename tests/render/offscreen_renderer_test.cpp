#include "render/offscreen_renderer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "core/error.h"
#include "render/palette.h"
#include "render/png_writer.h"
#include "test_util.h"

namespace inspire {
namespace {

namespace fs = std::filesystem;
using test::make_box;
using test::make_sphere;
using test::merge;

// Where pictures for a person to look at go: $INSPIRE_RENDER_CHECK_DIR when set, else a
// scratch directory under the test temp dir.
fs::path check_dir() {
  const char* env = std::getenv("INSPIRE_RENDER_CHECK_DIR");
  fs::path d = env && *env ? fs::path(env) : fs::path(testing::TempDir()) / "inspire_render_check";
  fs::create_directories(d);
  return d;
}

// One renderer for the whole test binary (context creation is the slow part).
OffscreenRenderer& renderer() {
  static OffscreenRenderer r;
  return r;
}

RenderOptions small_options(int w = 128, int h = 128) {
  RenderOptions o;
  o.width = w;
  o.height = h;
  return o;
}

Image crop(const Image& img, int x0, int y0, int w, int h) {
  Image out(w, h, Vec3::Zero());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) std::copy(img.pixel(x0 + x, y0 + y), img.pixel(x0 + x, y0 + y) + 4, out.pixel(x, y));
  return out;
}

bool is_color(const std::uint8_t* p, const Vec3& c, int tol) {
  for (int k = 0; k < 3; ++k)
    if (std::abs(static_cast<int>(p[k]) - static_cast<int>(to_byte(c[k]))) > tol) return false;
  return true;
}

int count_not(const Image& img, const Vec3& bg, int tol = 3) {
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += !is_color(img.pixel(x, y), bg, tol);
  return n;
}

int count_near(const Image& img, const Vec3& c, int tol) {
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += is_color(img.pixel(x, y), c, tol);
  return n;
}

// Pixels whose chromaticity (rgb / (r + g + b)) is within tol of that of c: robust to shading.
int count_hue(const Image& img, const Vec3& c, float tol = 0.06f) {
  const Vec3 ref = c / c.sum();
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const std::uint8_t* p = img.pixel(x, y);
      const Vec3 v(p[0], p[1], p[2]);
      if (v.sum() < 30.0f) continue;
      n += (v / v.sum() - ref).cwiseAbs().maxCoeff() < tol;
    }
  return n;
}

// Bounding box [x0, x1] by [y0, y1] of pixels differing from the background; x0 = -1 if none.
std::array<int, 4> content_box(const Image& img, const Vec3& bg) {
  std::array<int, 4> b = {-1, -1, -1, -1};
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (!is_color(img.pixel(x, y), bg, 3)) {
        if (b[0] < 0) b = {x, x, y, y};
        b[0] = std::min(b[0], x);
        b[1] = std::max(b[1], x);
        b[2] = std::min(b[2], y);
        b[3] = std::max(b[3], y);
      }
  return b;
}

float mean_luma(const Image& img, const Vec3& bg) {
  double s = 0;
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (!is_color(img.pixel(x, y), bg, 3)) {
        const std::uint8_t* p = img.pixel(x, y);
        s += (p[0] + p[1] + p[2]) / 3.0;
        ++n;
      }
  return n ? static_cast<float>(s / n) : 0.0f;
}

Mesh flip_faces(Mesh m, double fraction, unsigned seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution flip(fraction);
  for (int f = 0; f < m.num_faces(); ++f)
    if (flip(rng)) std::swap(m.F(f, 1), m.F(f, 2));
  return m;
}

TEST(OffscreenRenderer, SphereFillsEveryViewOnBackground) {
  const Mesh sphere = make_sphere(Vec3(0.3f, -0.2f, 0.5f), 0.7f, 3);
  RenderOptions o = small_options(160, 120);
  RenderItem it;
  it.mesh = &sphere;
  it.color = Vec3(0.8f, 0.8f, 0.8f);
  const Image img = renderer().render({it}, o);
  ASSERT_EQ(img.width, 2 * 160);  // 4 default views in a 2 by 2 grid
  ASSERT_EQ(img.height, 2 * 120);
  ASSERT_EQ(img.rgba.size(), static_cast<size_t>(img.width) * img.height * 4);
  for (auto [x, y] : {std::pair{0, 0}, {img.width - 1, 0}, {0, img.height - 1}, {img.width - 1, img.height - 1}})
    EXPECT_TRUE(is_color(img.pixel(x, y), o.background, 0)) << x << "," << y;
  for (int k = 0; k < 4; ++k) {
    const Image tile = crop(img, (k % 2) * 160, (k / 2) * 120, 160, 120);
    EXPECT_FALSE(is_color(tile.pixel(80, 60), o.background, 10)) << "view " << k;
    // Framed: the disc spans (1 - margin) of the shorter side, centred, touching no border.
    const auto b = content_box(tile, o.background);
    ASSERT_GE(b[0], 0) << "view " << k;
    EXPECT_GT(b[0], 0);
    EXPECT_LT(b[1], 159);
    EXPECT_GT(b[2], 0);
    EXPECT_LT(b[3], 119);
    const float span = static_cast<float>(b[3] - b[2] + 1) / 120.0f;
    EXPECT_GT(span, 0.88f) << "view " << k;
    EXPECT_NEAR((b[0] + b[1]) / 2.0, 79.5, 2.0) << "view " << k;
    EXPECT_NEAR((b[2] + b[3]) / 2.0, 59.5, 2.0) << "view " << k;
    // Lit: a range of shades across the sphere, none brighter than the material allows.
    int lo = 255, hi = 0;
    for (int y = 0; y < 120; ++y)
      for (int x = 0; x < 160; ++x)
        if (!is_color(tile.pixel(x, y), o.background, 3)) {
          lo = std::min<int>(lo, tile.pixel(x, y)[1]);
          hi = std::max<int>(hi, tile.pixel(x, y)[1]);
        }
    EXPECT_GT(hi - lo, 60) << "view " << k;
    // Opaque output.
    EXPECT_EQ(tile.pixel(80, 60)[3], 255);
  }
  write_png(img, check_dir() / "sphere.png");
  RenderOptions lab = o;
  lab.width = lab.height = 256;
  lab.label_views = true;
  write_png(renderer().render({it}, lab), check_dir() / "sphere_labeled.png");
}

TEST(OffscreenRenderer, TwoSidedLightingIgnoresOrientation) {
  // Polygon soups have inconsistent orientation: a sphere with every face flipped, or a
  // random half flipped, must look like the consistently oriented one.
  const Mesh s = make_sphere(Vec3::Zero(), 1.0f, 3);
  const Mesh all = flip_faces(s, 1.0, 1), half = flip_faces(s, 0.5, 7);
  RenderOptions o = small_options(96, 96);
  o.views = {{30.0f, 20.0f, ""}};
  auto draw = [&](const Mesh& m) {
    RenderItem it;
    it.mesh = &m;
    return renderer().render({it}, o);
  };
  const Image a = draw(s), b = draw(all), c = draw(half);
  const float la = mean_luma(a, o.background);
  EXPECT_GT(la, 60.0f);
  EXPECT_NEAR(mean_luma(b, o.background), la, 0.03f * la);
  EXPECT_NEAR(mean_luma(c, o.background), la, 0.03f * la);
  int differ = 0;
  for (size_t k = 0; k < a.rgba.size(); k += 4) differ += std::abs(a.rgba[k] - c.rgba[k]) > 8;
  EXPECT_LT(differ, 96 * 96 / 50);
}

TEST(OffscreenRenderer, TwoSegmentsInDistinctColours) {
  // Two boxes side by side as one soup with per-face segment labels.
  const Mesh pair = merge(make_box(Vec3(0, 0, 0), Vec3(1, 1, 1)), make_box(Vec3(1.5f, 0.2f, 0), Vec3(2.5f, 1.2f, 1)));
  std::vector<int> labels(pair.num_faces());
  for (int f = 0; f < pair.num_faces(); ++f) labels[static_cast<size_t>(f)] = pair.face_node[static_cast<size_t>(f)] + 1;
  RenderItem it;
  it.mesh = &pair;
  it.face_colors = face_colors_from_labels(labels);
  const Vec3 c0 = segment_color(0), c1 = segment_color(1);
  EXPECT_TRUE(it.face_colors.front().isApprox(c0));
  EXPECT_TRUE(it.face_colors.back().isApprox(c1));

  RenderOptions o = small_options(128, 96);
  const Image lit = renderer().render({it}, o);
  write_png(lit, check_dir() / "boxes_two_segments.png");
  for (int k = 0; k < 4; ++k) {
    const Image tile = crop(lit, (k % 2) * 128, (k / 2) * 96, 128, 96);
    const int total = 128 * 96;
    EXPECT_GT(count_hue(tile, c0), total / 40) << "view " << k;
    EXPECT_GT(count_hue(tile, c1), total / 40) << "view " << k;
  }
  // In the front view the boxes are side by side: colour 0 left of colour 1.
  {
    const Image front = crop(lit, 128, 0, 128, 96);
    double x0 = 0, x1 = 0;
    int n0 = 0, n1 = 0;
    for (int y = 0; y < 96; ++y)
      for (int x = 0; x < 128; ++x) {
        Image px(1, 1, Vec3::Zero());
        std::copy(front.pixel(x, y), front.pixel(x, y) + 4, px.pixel(0, 0));
        if (count_hue(px, c0)) x0 += x, ++n0;
        if (count_hue(px, c1)) x1 += x, ++n1;
      }
    ASSERT_GT(n0, 0);
    ASSERT_GT(n1, 0);
    EXPECT_LT(x0 / n0 + 20, x1 / n1);
  }
  // Unlit: the exact palette colours.
  o.lighting = false;
  const Image flat = renderer().render({it}, o);
  EXPECT_GT(count_near(flat, c0, 2), 4 * 128 * 96 / 40);
  EXPECT_GT(count_near(flat, c1, 2), 4 * 128 * 96 / 40);
  EXPECT_EQ(count_near(flat, c0, 2) + count_near(flat, c1, 2) + count_near(flat, o.background, 2),
            flat.width * flat.height);
}

TEST(OffscreenRenderer, EmptyItemsGiveBackground) {
  RenderOptions o = small_options(40, 30);
  o.background = Vec3(0.2f, 0.3f, 0.4f);
  const Image img = renderer().render({}, o);
  EXPECT_EQ(img.width, 80);
  EXPECT_EQ(img.height, 60);
  EXPECT_EQ(count_near(img, o.background, 1), 80 * 60);
  const Image one = render_views({}, o);  // free function, own context
  EXPECT_EQ(one.rgba, img.rgba);
  // An item without faces also gives background.
  Mesh empty;
  RenderItem it;
  it.mesh = &empty;
  EXPECT_EQ(renderer().render({it}, o).rgba, img.rgba);
}

TEST(OffscreenRenderer, BadInputThrowsInputError) {
  const Mesh box = make_box(Vec3::Zero(), Vec3::Ones());
  RenderItem ok;
  ok.mesh = &box;
  RenderOptions o = small_options(32, 32);
  {
    RenderItem it;  // null mesh
    EXPECT_THROW(renderer().render({it}, o), InputError);
  }
  {
    RenderItem it = ok;
    it.face_colors.assign(5, Vec3::Ones());
    EXPECT_THROW(renderer().render({it}, o), InputError);
  }
  {
    RenderItem it = ok;
    it.faces = {0, 12};
    EXPECT_THROW(renderer().render({it}, o), InputError);
  }
  {
    Mesh bad = box;
    bad.F(3, 1) = 8;
    RenderItem it = ok;
    it.mesh = &bad;
    EXPECT_THROW(renderer().render({it}, o), InputError);
  }
  for (float a : {0.0f, -1.0f, 1.5f, std::nanf("")}) {
    RenderItem it = ok;
    it.alpha = a;
    EXPECT_THROW(renderer().render({it}, o), InputError) << a;
  }
  {
    RenderOptions b = o;
    b.width = 0;
    EXPECT_THROW(renderer().render({ok}, b), InputError);
    b = o;
    b.height = 100000;
    EXPECT_THROW(renderer().render({ok}, b), InputError);
    b = o;
    b.views.clear();
    EXPECT_THROW(renderer().render({ok}, b), InputError);
    EXPECT_THROW(render_views({ok}, b), InputError);
    b = o;
    b.up_axis = 3;
    EXPECT_THROW(renderer().render({ok}, b), InputError);
    b = o;
    b.margin = 1.0f;
    EXPECT_THROW(renderer().render({ok}, b), InputError);
  }
  // A non-finite vertex drops its faces but not the picture.
  Mesh nan_box = box;
  nan_box.V(0, 0) = std::nanf("");
  RenderItem it = ok;
  it.mesh = &nan_box;
  const Image img = renderer().render({it}, o);
  EXPECT_GT(count_not(img, o.background), 0);
}

TEST(OffscreenRenderer, ViewOrientationAndUpAxis) {
  // A big box with a small marker box on its +Z (front) side, Y up.
  const Mesh body = make_box(Vec3(-1, -1, -1), Vec3(1, 1, 1));
  const Mesh marker = make_box(Vec3(-0.2f, -0.2f, 1.0f), Vec3(0.2f, 0.2f, 1.6f));
  RenderItem a, b;
  a.mesh = &body;
  b.mesh = &marker;
  b.color = kHighlightColor;
  RenderOptions o = small_options(100, 100);
  o.lighting = false;
  auto marker_centre = [&](const ViewAngle& v) {
    const Image img = renderer().render_view({a, b}, v, o);
    double sx = 0, sy = 0;
    int n = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x)
        if (is_color(img.pixel(x, y), kHighlightColor, 2)) sx += x, sy += y, ++n;
    EXPECT_GT(n, 0) << v.label;
    return std::pair{sx / std::max(n, 1), sy / std::max(n, 1)};
  };
  const auto top = marker_centre({0, 90, "top"});
  EXPECT_GT(top.second, 60.0);  // the front is at the bottom of the top view
  EXPECT_NEAR(top.first, 49.5, 3.0);
  const auto side = marker_centre({90, 0, "side"});
  EXPECT_LT(side.first, 40.0);  // seen from +X, the front (+Z) is on the left
  EXPECT_NEAR(side.second, 49.5, 3.0);
  const auto front = marker_centre({0, 0, "front"});
  EXPECT_NEAR(front.first, 49.5, 3.0);  // the marker faces the camera, centred
  EXPECT_NEAR(front.second, 49.5, 3.0);

  // Z up: a box tall in Z looks tall in the front view; with Y up the same view sees its
  // square XY footprint.
  const Mesh tall = make_box(Vec3(0, 0, 0), Vec3(1, 1, 3));
  RenderItem t;
  t.mesh = &tall;
  RenderOptions z = small_options(100, 100);
  z.up_axis = 2;
  const auto bz = content_box(renderer().render_view({t}, {0, 0, ""}, z), z.background);
  EXPECT_GT(bz[3] - bz[2], 2.5 * (bz[1] - bz[0]));
  z.up_axis = 1;
  const auto by = content_box(renderer().render_view({t}, {0, 0, ""}, z), z.background);
  EXPECT_NEAR(by[3] - by[2], by[1] - by[0], 3);
}

TEST(OffscreenRenderer, TransformMovesItems) {
  const Mesh box = make_box(Vec3::Zero(), Vec3::Ones());
  RenderItem a, b;
  a.mesh = b.mesh = &box;
  a.color = segment_color(1);
  b.color = segment_color(2);
  b.transform.block<3, 1>(0, 3) = Vec3(3, 0, 0);  // b to the right of a
  RenderOptions o = small_options(120, 60);
  o.lighting = false;
  const Image img = renderer().render_view({a, b}, {0, 0, ""}, o);
  const Image left = crop(img, 0, 0, 60, 60), right = crop(img, 60, 0, 60, 60);
  EXPECT_GT(count_near(left, a.color, 2), 200);
  EXPECT_EQ(count_near(left, b.color, 2), 0);
  EXPECT_GT(count_near(right, b.color, 2), 200);
  EXPECT_EQ(count_near(right, a.color, 2), 0);
}

TEST(OffscreenRenderer, HighlightOverFaintSourceAndWireframe) {
  // Source model drawn faintly; a highlighted subset of its faces in red.
  const Mesh box = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  // make_box quads: index 0 = z lo, 1 = z hi (faces 0,1 and 2,3).
  RenderItem faint, red;
  faint.mesh = red.mesh = &box;
  faint.alpha = 0.2f;
  faint.color = Vec3(0.3f, 0.3f, 0.3f);
  red.faces = {2, 3};  // the +Z face, towards the front camera
  red.color = kHighlightColor;
  RenderOptions o = small_options(100, 100);
  o.lighting = false;
  Image img = renderer().render_view({faint, red}, {0, 0, ""}, o);
  // The coplanar faint faces do not tint the highlight in front.
  EXPECT_GT(count_near(img, kHighlightColor, 2), 100 * 100 / 2);
  // Highlight on the -Z face: seen through the faint front face, still reddish.
  red.faces = {0, 1};
  img = renderer().render_view({faint, red}, {0, 0, ""}, o);
  EXPECT_EQ(count_near(img, kHighlightColor, 2), 0);
  const std::uint8_t* c = img.pixel(50, 50);
  EXPECT_GT(c[0], c[1] + 80);
  EXPECT_GT(c[0], c[2] + 80);
  // Faint alone: a light, see-through grey.
  img = renderer().render_view({faint}, {0, 0, ""}, o);
  EXPECT_GT(img.pixel(50, 50)[1], 150);
  EXPECT_LT(img.pixel(50, 50)[1], 250);

  // Lit view for a person.
  RenderOptions lit = small_options(200, 200);
  red.faces = {0, 1, 2, 3};
  write_png(renderer().render({faint, red}, lit), check_dir() / "highlight_faint.png");

  // Wireframe: only lines; edges overlay: dark lines on a lit fill.
  RenderItem wire;
  wire.mesh = &box;
  wire.wireframe = true;
  wire.color = Vec3(0, 0, 0);
  const Image w = renderer().render_view({wire}, {35, 25, ""}, small_options(100, 100));
  const int lines = count_not(w, Vec3::Ones());
  EXPECT_GT(lines, 100);
  EXPECT_LT(lines, 100 * 100 / 6);
  RenderItem solid;
  solid.mesh = &box;
  const Image s = renderer().render_view({solid}, {35, 25, ""}, small_options(100, 100));
  EXPECT_GT(count_not(s, Vec3::Ones()), 100 * 100 / 3);
  solid.edges = true;
  const Image e = renderer().render_view({solid}, {35, 25, ""}, small_options(100, 100));
  EXPECT_EQ(count_near(s, solid.edge_color, 25), 0);
  EXPECT_GT(count_near(e, solid.edge_color, 25), 100);

  const Mesh sphere = make_sphere(Vec3(0.5f, 0.5f, 0.5f), 0.3f, 2);
  RenderItem ball;
  ball.mesh = &sphere;
  ball.color = kHighlightColor;
  RenderItem wbox = wire;
  wbox.color = Vec3(0.4f, 0.4f, 0.4f);
  write_png(renderer().render({ball, wbox}, small_options(200, 200)), check_dir() / "wireframe_context.png");
}

TEST(OffscreenRenderer, RendererIsReusableAndDeterministic) {
  const Mesh s = make_sphere(Vec3::Zero(), 1.0f, 2);
  RenderItem it;
  it.mesh = &s;
  OffscreenRenderer r;
  EXPECT_FALSE(r.gl_renderer().empty());
  const Image a = r.render({it}, small_options(64, 48));
  const Image b = r.render({it}, small_options(200, 100));  // a different buffer size
  const Image c = r.render({it}, small_options(64, 48));
  EXPECT_EQ(b.width, 400);
  EXPECT_EQ(b.height, 200);
  EXPECT_EQ(a.rgba, c.rgba);
  OffscreenRenderer moved = std::move(r);
  EXPECT_EQ(moved.render({it}, small_options(64, 48)).rgba, a.rgba);
  // Columns: 4 views in one row.
  RenderOptions row = small_options(64, 48);
  row.columns = 4;
  const Image d = moved.render({it}, row);
  EXPECT_EQ(d.width, 256);
  EXPECT_EQ(d.height, 48);
  // 3 views in 2 columns leave an unused background cell.
  row.columns = 2;
  row.views.resize(3);
  const Image e = moved.render({it}, row);
  EXPECT_EQ(e.width, 128);
  EXPECT_EQ(e.height, 96);
  EXPECT_EQ(count_not(crop(e, 64, 48, 64, 48), row.background), 0);
}

TEST(OffscreenRenderer, OneRendererPerThreadRunsConcurrently) {
  const Mesh s = make_sphere(Vec3::Zero(), 1.0f, 3);
  RenderItem it;
  it.mesh = &s;
  it.face_colors = face_colors_from_labels(std::vector<int>(static_cast<size_t>(s.num_faces()), 4));
  const RenderOptions o = small_options(96, 64);
  const Image ref = renderer().render({it}, o);
  std::vector<Image> out(2);
  std::vector<std::string> errors(2);
  {
    std::vector<std::thread> threads;
    for (int t = 0; t < 2; ++t)
      threads.emplace_back([&, t] {
        try {
          OffscreenRenderer r;
          for (int k = 0; k < 3; ++k) out[static_cast<size_t>(t)] = r.render({it}, o);
        } catch (const std::exception& e) {
          errors[static_cast<size_t>(t)] = e.what();
        }
      });
    for (auto& th : threads) th.join();
  }
  for (int t = 0; t < 2; ++t) {
    EXPECT_EQ(errors[static_cast<size_t>(t)], "");
    EXPECT_EQ(out[static_cast<size_t>(t)].rgba, ref.rgba) << "thread " << t;
  }
  // The shared renderer handed to another thread between calls.
  Image other;
  std::thread([&] { other = renderer().render({it}, o); }).join();
  EXPECT_EQ(other.rgba, ref.rgba);
}

TEST(Palette, ColoursAreDistinct) {
  const std::vector<Vec3> c12 = distinct_colors(12);
  ASSERT_EQ(c12.size(), 12u);
  float min12 = 10;
  for (size_t i = 0; i < c12.size(); ++i) {
    EXPECT_GE(c12[i].minCoeff(), 0.0f);
    EXPECT_LE(c12[i].maxCoeff(), 1.0f);
    EXPECT_GT((c12[i] - kUnlabeledColor).norm(), 0.35f);
    EXPECT_GT((c12[i] - Vec3::Ones()).norm(), 0.5f);
    for (size_t j = 0; j < i; ++j) min12 = std::min(min12, (c12[i] - c12[j]).norm());
  }
  EXPECT_GE(min12, 0.3f);
  const std::vector<Vec3> c64 = distinct_colors(64);
  float min64 = 10;
  for (size_t i = 0; i < c64.size(); ++i) {
    EXPECT_GE(c64[i].minCoeff(), 0.0f);
    EXPECT_LE(c64[i].maxCoeff(), 1.0f);
    if (i > 0) {
      EXPECT_GT((c64[i] - c64[i - 1]).norm(), 0.2f) << i;
    }
    for (size_t j = 0; j < i; ++j) min64 = std::min(min64, (c64[i] - c64[j]).norm());
  }
  EXPECT_GT(min64, 0.02f);
  EXPECT_TRUE(distinct_colors(0).empty());
  EXPECT_TRUE(distinct_colors(-3).empty());
  EXPECT_TRUE(segment_color(-1).isApprox(kUnlabeledColor));
  EXPECT_TRUE(segment_color(0).isApprox(kHighlightColor));

  const std::vector<Vec3> fc = face_colors_from_labels({7, 7, 3, -1, 12});
  ASSERT_EQ(fc.size(), 5u);
  EXPECT_TRUE(fc[2].isApprox(segment_color(0)));  // smallest label first
  EXPECT_TRUE(fc[0].isApprox(segment_color(1)));
  EXPECT_TRUE(fc[1].isApprox(segment_color(1)));
  EXPECT_TRUE(fc[3].isApprox(kUnlabeledColor));
  EXPECT_TRUE(fc[4].isApprox(segment_color(2)));
}

std::uint32_t be32(const std::vector<unsigned char>& b, size_t at) {
  return (std::uint32_t(b[at]) << 24) | (std::uint32_t(b[at + 1]) << 16) | (std::uint32_t(b[at + 2]) << 8) | b[at + 3];
}

TEST(PngWriter, WritesAValidPngThatReadsBack) {
  Image img(37, 21, Vec3(0.1f, 0.5f, 0.9f));
  for (int x = 0; x < 37; ++x) img.pixel(x, 5)[0] = static_cast<std::uint8_t>(7 * x);
  img.pixel(36, 20)[3] = 128;
  const fs::path p = fs::path(testing::TempDir()) / "inspire_png_writer_test.png";
  write_png(img, p);
  std::ifstream f(p, std::ios::binary);
  const std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 33u);
  const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  EXPECT_TRUE(std::equal(sig, sig + 8, bytes.begin()));
  EXPECT_EQ(std::string(bytes.begin() + 12, bytes.begin() + 16), "IHDR");
  EXPECT_EQ(be32(bytes, 16), 37u);
  EXPECT_EQ(be32(bytes, 20), 21u);
  EXPECT_EQ(bytes[24], 8);  // bit depth
  EXPECT_EQ(bytes[25], 6);  // colour type RGBA
  const Image back = read_png(p);
  EXPECT_EQ(back.width, 37);
  EXPECT_EQ(back.height, 21);
  EXPECT_EQ(back.rgba, img.rgba);
  EXPECT_EQ(encode_png(img), bytes);
  fs::remove(p);

  EXPECT_THROW(write_png(Image(), p), InputError);
  Image broken = img;
  broken.rgba.pop_back();
  EXPECT_THROW(encode_png(broken), InputError);
  EXPECT_THROW(write_png(img, fs::path(testing::TempDir()) / "no_such_dir_x" / "a.png"), InputError);
  EXPECT_THROW(read_png(fs::path(testing::TempDir()) / "no_such_file.png"), InputError);
  EXPECT_THROW(Image(-1, 3, Vec3::Zero()), InputError);
}

TEST(PngWriter, TileImagesMakesAGridWithCaptions) {
  const std::vector<Image> ims = {Image(30, 20, Vec3(1, 0, 0)), Image(20, 20, Vec3(0, 1, 0)), Image(30, 10, Vec3(0, 0, 1))};
  TileOptions t;
  t.columns = 2;
  t.padding = 4;
  t.background = Vec3(1, 1, 1);
  const Image g = tile_images(ims, t);
  EXPECT_EQ(g.width, 2 * 30 + 3 * 4);
  EXPECT_EQ(g.height, 2 * 20 + 3 * 4);
  EXPECT_TRUE(is_color(g.pixel(4 + 15, 4 + 10), Vec3(1, 0, 0), 0));
  EXPECT_TRUE(is_color(g.pixel(4 + 30 + 4 + 15, 4 + 10), Vec3(0, 1, 0), 0));
  EXPECT_TRUE(is_color(g.pixel(4 + 1, 4 + 20 + 4 + 10), Vec3(0, 0, 1), 0));  // centred vertically
  EXPECT_TRUE(is_color(g.pixel(4 + 1, 4 + 20 + 4 + 2), t.background, 0));
  EXPECT_TRUE(is_color(g.pixel(4 + 30 + 4 + 2, 4 + 10), t.background, 0));  // green is 20 wide, centred
  EXPECT_TRUE(is_color(g.pixel(0, 0), t.background, 0));
  EXPECT_EQ(count_near(crop(g, 38, 28, 30, 20), t.background, 0), 30 * 20);  // unused cell
  EXPECT_EQ(count_near(g, Vec3(1, 0, 0), 0), 30 * 20);

  t.labels = {"#1 chair", "", "leg"};
  const Image lg = tile_images(ims, t);
  EXPECT_LT(count_near(lg, Vec3(1, 0, 0), 0), 30 * 20);  // the caption covers some red
  EXPECT_EQ(count_near(lg, Vec3(0, 1, 0), 0), 20 * 20);  // no caption
  EXPECT_GT(count_near(lg, Vec3(0, 0, 0), 0), 10);       // black text

  t.labels = {"a"};
  EXPECT_THROW(tile_images(ims, t), InputError);
  EXPECT_EQ(tile_images({}, TileOptions{}).width, 0);

  Image txt(120, 20, Vec3(1, 1, 1));
  const int w = draw_text(txt, 2, 2, "Hello 3/4", Vec3(0, 0, 0), 2);
  EXPECT_GT(w, 40);
  EXPECT_GT(count_near(txt, Vec3(0, 0, 0), 0), 40);
  EXPECT_EQ(draw_text(txt, 2, 2, "", Vec3(0, 0, 0)), 0);
}

// Real data: a labeled chair soup, segments in distinct colours, several views.
Mesh read_off(const fs::path& p) {
  std::ifstream f(p);
  std::string magic;
  f >> magic;
  int nv = 0, nf = 0, ne = 0;
  f >> nv >> nf >> ne;
  Mesh m;
  m.V.resize(nv, 3);
  for (int i = 0; i < nv; ++i) f >> m.V(i, 0) >> m.V(i, 1) >> m.V(i, 2);
  m.F.resize(nf, 3);
  for (int i = 0; i < nf; ++i) {
    int k = 0;
    f >> k >> m.F(i, 0) >> m.F(i, 1) >> m.F(i, 2);
    for (int j = 3; j < k; ++j) f >> ne;  // polygons: keep the first triangle only
  }
  m.face_node.assign(static_cast<size_t>(nf), 0);
  return m;
}

TEST(OffscreenRenderer, LabeledChairFromTheLibrary) {
  const auto dir = test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "labeled PSB not available";
  const fs::path off = *dir / "Chair" / "101.off", lab = *dir / "Chair" / "101_labels.txt";
  if (!fs::exists(off) || !fs::exists(lab)) GTEST_SKIP() << "Chair/101 not in the library";
  const Mesh m = read_off(off);
  ASSERT_GT(m.num_faces(), 100);
  std::vector<int> labels(static_cast<size_t>(m.num_faces()), -1);
  std::ifstream lf(lab);
  std::string name, line;
  int k = 0;
  while (std::getline(lf, name) && std::getline(lf, line)) {
    std::istringstream ss(line);
    for (int f; ss >> f;)
      if (f >= 1 && f <= m.num_faces()) labels[static_cast<size_t>(f - 1)] = k;
    ++k;
  }
  ASSERT_GE(k, 3);
  RenderItem it;
  it.mesh = &m;
  it.face_colors = face_colors_from_labels(labels);
  RenderOptions o = small_options(256, 256);
  o.label_views = true;
  const Image img = renderer().render({it}, o);
  write_png(img, check_dir() / "chair_101_segments.png");
  // Every label shows up in the 3/4 view.
  const Image q = crop(img, 0, 0, 256, 256);
  for (int l = 0; l < k; ++l) EXPECT_GT(count_hue(q, segment_color(l), 0.05f), 20) << "label " << l;

  // A suggestion-style picture: one part in red on the faint source model, and the same
  // part on a wireframe of the model.
  RenderItem part, faint, wire;
  part.mesh = faint.mesh = wire.mesh = &m;
  for (int f = 0; f < m.num_faces(); ++f)
    if (labels[static_cast<size_t>(f)] == 1) part.faces.push_back(f);
  ASSERT_FALSE(part.faces.empty());
  part.color = kHighlightColor;
  faint.alpha = 0.15f;
  wire.wireframe = true;
  wire.alpha = 0.25f;
  wire.color = Vec3(0.3f, 0.3f, 0.3f);
  RenderOptions h = small_options(256, 256);
  const Image a = renderer().render({part, faint}, h);
  const Image b = renderer().render({part, wire}, h);
  write_png(tile_images({a, b}, TileOptions{2, 4, Vec3(1, 1, 1), {"faint", "wireframe"}}),
            check_dir() / "chair_101_highlight.png");
  EXPECT_GT(count_hue(a, kHighlightColor, 0.08f), 200);
  EXPECT_GT(count_hue(b, kHighlightColor, 0.08f), 200);
  EXPECT_GT(count_not(a, h.background), count_hue(a, kHighlightColor, 0.08f) + 1000);  // the faint rest shows
}

}  // namespace
}  // namespace inspire
