// inspire segment / inspire render
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <memory>
#include <utility>

#include "cli/subcommands.h"
#include "core/error.h"
#include "core/printable.h"
#include "io/export_mesh.h"
#include "io/load_mesh.h"
#include "library/analyze.h"
#include "render/offscreen_renderer.h"
#include "render/palette.h"
#include "render/png_writer.h"
#include "segmentation/segment_mesh.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

// The mesh (original units) and its segmentation computed in the unit cube.
struct Segmented {
  Mesh mesh;
  SegmentationResult seg;
  int up_axis = -1, up_sign = 1;  // LoadMeshResult's
};

Segmented segment_file(const std::string& path) {
  Segmented s;
  LoadMeshResult lr = load_mesh(path);
  s.mesh = std::move(lr.mesh);
  s.up_axis = lr.up_axis, s.up_sign = lr.up_sign;
  AnalyzeOptions ao;
  ShapeAnalysis a = analyze_mesh(s.mesh, ao);
  s.seg = segment_mesh(a.mesh, a.samples, ao.segmentation);
  return s;
}

struct SegmentArgs {
  std::string mesh, out;
  bool json = false;
};

int run_segment(const SegmentArgs& a) {
  const Segmented s = segment_file(a.mesh);
  if (!a.out.empty()) {
    // One node per segment, coloured, so any viewer shows the parts.
    std::vector<Mesh> parts(static_cast<std::size_t>(s.seg.num_segments));
    std::vector<ExportPart> out;
    for (int g = 0; g < s.seg.num_segments; ++g) {
      std::vector<int> faces;
      for (int f = 0; f < s.mesh.num_faces(); ++f)
        if (s.seg.face_segment[static_cast<std::size_t>(f)] == g) faces.push_back(f);
      parts[static_cast<std::size_t>(g)] = extract_faces(s.mesh, faces);
    }
    for (int g = 0; g < s.seg.num_segments; ++g)
      if (parts[static_cast<std::size_t>(g)].num_faces() > 0)
        out.push_back({"segment_" + std::to_string(g), &parts[static_cast<std::size_t>(g)], segment_color(g)});
    export_meshes(out, a.out);
  }
  nlohmann::json segs = nlohmann::json::array();
  for (int g = 0; g < s.seg.num_segments; ++g) {
    const SegmentStats& st = s.seg.segments[static_cast<std::size_t>(g)];
    segs.push_back({{"segment", g}, {"faces", st.faces}, {"area", st.area}, {"samples", st.samples}});
  }
  nlohmann::json j = {{"mesh", a.mesh},
                      {"faces", s.mesh.num_faces()},
                      {"segments", segs},
                      {"num_segments", s.seg.num_segments},
                      {"symmetry", s.seg.symmetry.found},
                      {"seconds", s.seg.timings.total}};
  if (!a.out.empty()) j["out"] = a.out;
  if (a.json) {
    std::cout << json_text(j, 2) << "\n";
  } else {
    std::printf("%d segments (%s symmetry plane) in %.2f s\n", s.seg.num_segments,
                s.seg.symmetry.found ? "with a" : "no", s.seg.timings.total);
    for (const auto& g : segs)
      std::printf("  segment %-3d %7d faces  area %.4g\n", g["segment"].get<int>(), g["faces"].get<int>(),
                  g["area"].get<double>());
  }
  return 0;
}

struct RenderArgs {
  std::string mesh, out;
  bool segments = false;
  int size = 512;
  std::string up = "auto";  // auto | x | y | z | -x | -y | -z
};

// The views' up direction: the file's own (LoadMeshResult::up_axis: glTF is +Y, FBX says it)
// unless --up names one; +Y when neither does (OBJ, STL, PLY, OFF, 3DS say nothing).
std::pair<int, int> render_up(const std::string& up, int file_axis, int file_sign) {
  if (up == "auto") return file_axis >= 0 ? std::pair{file_axis, file_sign} : std::pair{1, 1};
  const bool neg = up[0] == '-';
  return {up.back() - 'x', neg ? -1 : 1};
}

int run_render(const RenderArgs& a) {
  RenderOptions ro;
  ro.width = ro.height = a.size;
  ro.label_views = true;
  RenderItem item;
  Segmented s;
  if (a.segments) {
    s = segment_file(a.mesh);
    item.face_colors = face_colors_from_labels(s.seg.face_segment);
  } else {
    LoadMeshResult lr = load_mesh(a.mesh);
    s.mesh = std::move(lr.mesh);
    s.up_axis = lr.up_axis, s.up_sign = lr.up_sign;
  }
  const auto [axis, sign] = render_up(a.up, s.up_axis, s.up_sign);
  ro.up_axis = axis;
  if (sign < 0) {
    // Down is up: half a turn about the next axis puts the model's up end on +axis.
    const int about = (axis + 1) % 3;
    for (int k = 0; k < 3; ++k)
      if (k != about) item.transform(k, k) = -1;
  }
  item.mesh = &s.mesh;
  OffscreenRenderer renderer;
  write_png(renderer.render({item}, ro), a.out);
  std::printf("wrote %s (up: %s%c%s)\n", a.out.c_str(), sign < 0 ? "-" : "+", static_cast<char>('X' + axis),
              a.up == "auto" && s.up_axis < 0 ? ", assumed: the file does not say; --up sets it" : "");
  return 0;
}

}  // namespace

void register_segment_commands(CLI::App& app, Action& action) {
  auto sa = std::make_shared<SegmentArgs>();
  CLI::App* seg = app.add_subcommand("segment", "Segment a mesh into components (paper section 3.1)");
  seg->add_option("mesh", sa->mesh, "Mesh file")->required();
  seg->add_option("--out,-o", sa->out, "Write the mesh with one coloured node per segment (.glb, .ply, .obj, .fbx)");
  seg->add_flag("--json", sa->json, "Per-segment face count and area as JSON");
  seg->callback([&action, sa] { action = [sa] { return run_segment(*sa); }; });

  auto ra = std::make_shared<RenderArgs>();
  CLI::App* ren = app.add_subcommand("render", "Off-screen picture of a mesh from several views");
  ren->add_option("mesh", ra->mesh, "Mesh file")->required();
  ren->add_option("--out,-o", ra->out, "PNG file")->required();
  ren->add_flag("--segments", ra->segments, "Colour the segments");
  ren->add_option("--size", ra->size, "Pixels per view")->check(CLI::Range(64, 4096));
  ren->add_option("--up", ra->up,
                  "Which axis is up for the front / side / top views: auto (the file's own: glTF is +Y, FBX "
                  "says; +Y for OBJ, STL, PLY, OFF, 3DS, which do not), x, y, z, -x, -y or -z")
      ->check(CLI::IsMember({"auto", "x", "y", "z", "-x", "-y", "-z"}));
  ren->callback([&action, ra] { action = [ra] { return run_render(*ra); }; });
}

}  // namespace inspire
