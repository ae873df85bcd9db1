// `inspire render`: its front / side / top views follow the file's up axis (a Z-up FBX is seen
// standing, as its modeler shows it) or the one --up names.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include "cli_util.h"
#include "render/png_writer.h"

namespace fs = std::filesystem;

namespace {

fs::path dir() { return inspire::test::process_dir("inspire_render_cli_test"); }

// A 1 x 2 x 4 box (x, y, z) in ASCII FBX 7.4 whose global settings say Z is up.
std::string z_up_box_fbx() {
  std::string v, idx;
  for (int k = 0; k < 8; ++k)
    v += (k ? "," : "") + std::to_string(k & 1 ? 1 : 0) + "," + std::to_string(k & 2 ? 2 : 0) + "," + std::to_string(k & 4 ? 4 : 0);
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (int q = 0; q < 6; ++q)
    for (int c = 0; c < 4; ++c) idx += (q || c ? "," : "") + std::to_string(c == 3 ? -quads[q][c] - 1 : quads[q][c]);
  return "; FBX 7.4.0 project file\nFBXHeaderExtension:  {\n\tFBXHeaderVersion: 1003\n\tFBXVersion: 7400\n}\n"
         "GlobalSettings:  {\n\tVersion: 1000\n\tProperties70:  {\n"
         "\t\tP: \"UpAxis\", \"int\", \"Integer\", \"\",2\n\t\tP: \"UpAxisSign\", \"int\", \"Integer\", \"\",1\n"
         "\t\tP: \"FrontAxis\", \"int\", \"Integer\", \"\",1\n\t\tP: \"FrontAxisSign\", \"int\", \"Integer\", \"\",-1\n"
         "\t\tP: \"CoordAxis\", \"int\", \"Integer\", \"\",0\n\t\tP: \"CoordAxisSign\", \"int\", \"Integer\", \"\",1\n\t}\n}\n"
         "Objects:  {\n\tGeometry: 1000, \"Geometry::box\", \"Mesh\" {\n\t\tVertices: *24 {\n\t\t\ta: " + v +
         "\n\t\t}\n\t\tPolygonVertexIndex: *24 {\n\t\t\ta: " + idx +
         "\n\t\t}\n\t}\n\tModel: 2000, \"Model::box\", \"Mesh\" {\n\t\tVersion: 232\n\t}\n}\n"
         "Connections:  {\n\tC: \"OO\",1000,2000\n\tC: \"OO\",2000,0\n}\n";
}

// Height over width of the shaded model in grid cell `cell` (row-major, 2 columns) of a
// render of `size` pixels per view: the box of pixels that are neither background (white) nor
// caption text (black).
double aspect_of_cell(const inspire::Image& img, int cell, int size) {
  const int x0 = (cell % 2) * size, y0 = (cell / 2) * size;
  int minx = size, maxx = -1, miny = size, maxy = -1;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const std::uint8_t* p = img.pixel(x0 + x, y0 + y);
      const int hi = std::max({p[0], p[1], p[2]});
      if (hi > 245 || hi < 30) continue;
      minx = std::min(minx, x), maxx = std::max(maxx, x), miny = std::min(miny, y), maxy = std::max(maxy, y);
    }
  if (maxx < minx) return 0;
  return double(maxy - miny + 1) / double(maxx - minx + 1);
}

}  // namespace

TEST(RenderCli, ViewsFollowTheFilesUpAxisOrTheOneGiven) {
  const fs::path fbx = dir() / "tall.fbx";
  std::ofstream(fbx) << z_up_box_fbx();
  const fs::path png = dir() / "tall.png";
  const auto r = inspire::test::run_inspire_in(dir(), "render " + fbx.string() + " --out " + png.string() + " --size 128");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("up: +Z"), std::string::npos) << r.out;
  const inspire::Image img = inspire::read_png(png);
  ASSERT_EQ(img.width, 256);
  // Views: 3/4, front, side, top. Standing on Z: the front sees x by z (1 x 4), the side y by z
  // (2 x 4), the top x by y.
  EXPECT_GT(aspect_of_cell(img, 1, 128), 3.0);
  EXPECT_GT(aspect_of_cell(img, 2, 128), 1.6);
  EXPECT_LT(aspect_of_cell(img, 2, 128), 2.5);
  const double top = aspect_of_cell(img, 3, 128);
  EXPECT_TRUE((top > 1.6 && top < 2.5) || (top > 0.4 && top < 0.62)) << top;

  // --up y overrides the file: the front then looks along z at x by y (1 x 2).
  const auto y = inspire::test::run_inspire_in(dir(), "render " + fbx.string() + " --out " + png.string() + " --size 128 --up y");
  ASSERT_EQ(y.code, 0) << y.err;
  const double front_y = aspect_of_cell(inspire::read_png(png), 1, 128);
  EXPECT_GT(front_y, 1.6);
  EXPECT_LT(front_y, 2.5);

  // A format that does not say: Y is assumed, and the output says so.
  const fs::path obj = dir() / "tri.obj";
  std::ofstream(obj) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  const auto o = inspire::test::run_inspire_in(dir(), "render " + obj.string() + " --out " + png.string() + " --size 64");
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("assumed"), std::string::npos) << o.out;
}
