#include "server/card_preview.h"

#include <nlohmann/json.hpp>

#include <map>
#include <memory>
#include <mutex>
#include <optional>

#include "core/error.h"
#include "io/load_mesh.h"
#include "render/offscreen_renderer.h"
#include "render/png_writer.h"
#include "suggest/suggest.h"
#include "suggest/suggestion_library.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace inspire {

namespace {

struct PreviewError {
  int status;
  std::string message;
};

// The renderer, made on first use, and the PNGs made so far (cleared when it grows past a
// bound: previews are cheap to make again).
struct PreviewCache {
  std::mutex mu;
  std::unique_ptr<OffscreenRenderer> renderer;
  std::optional<std::string> renderer_error;
  std::map<std::string, std::string> png;  // "lib|id|size" -> bytes
  std::size_t bytes = 0;
};

constexpr std::size_t kMaxCacheBytes = 64u << 20;

std::string render_preview(PreviewCache& cache, const SuggestionLibrary& lib, const std::string& lib_name,
                           const std::string& id, int size) {
  std::pair<int, int> ms;
  try {
    ms = parse_suggestion_id(id, lib);
  } catch (const InputError& e) {
    throw PreviewError{404, e.what()};
  }
  const ModelRecord& rec = lib.index().models()[static_cast<std::size_t>(ms.first)];
  const std::string key = lib_name + "|" + id + "|" + std::to_string(size);
  {
    std::lock_guard lock(cache.mu);
    if (auto it = cache.png.find(key); it != cache.png.end()) return it->second;
  }
  LoadMeshResult src;
  try {
    src = load_mesh(rec.path);
  } catch (const InputError&) {
    throw PreviewError{410, "model " + std::to_string(rec.id) + " of library '" + lib_name + "': its source file can no longer be read"};
  }
  const std::vector<int>& face_segment = lib.model(ms.first).face_segment;
  if (src.mesh.num_faces() != rec.faces || static_cast<int>(face_segment.size()) != rec.faces)
    throw PreviewError{410, "model " + std::to_string(rec.id) + " of library '" + lib_name +
                                "': its file changed since it was indexed; run `inspire index` again"};
  RenderItem part, context;
  for (int f = 0; f < src.mesh.num_faces(); ++f)
    if (face_segment[static_cast<std::size_t>(f)] == ms.second) part.faces.push_back(f);
  part.mesh = context.mesh = &src.mesh;
  part.color = Vec3(0.9f, 0.2f, 0.15f);  // the suggestion red of the web UI and the contact sheets
  context.alpha = 0.15f;
  RenderOptions ro;
  ro.width = ro.height = size;
  ro.views = {default_views().front()};  // the 3/4 view
  ro.up_axis = src.up_axis >= 0 ? src.up_axis : 1;
  std::lock_guard lock(cache.mu);
  if (!cache.renderer && !cache.renderer_error) {
    try {
      cache.renderer = std::make_unique<OffscreenRenderer>();
    } catch (const RenderError& e) {
      cache.renderer_error = e.what();
    }
  }
  if (!cache.renderer) throw PreviewError{503, "previews are not available: " + *cache.renderer_error};
  const std::vector<std::uint8_t> bytes = encode_png(cache.renderer->render({part, context}, ro));
  std::string out(bytes.begin(), bytes.end());
  if (cache.bytes + out.size() > kMaxCacheBytes) cache.png.clear(), cache.bytes = 0;
  cache.png[key] = out;
  cache.bytes += out.size();
  return out;
}

void reply_error(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(nlohmann::json{{"error", message}, {"status", status}}.dump(), "application/json");
}

}  // namespace

void register_card_preview_route(httplib::Server& http, FindSuggestionLibrary find) {
  auto cache = std::make_shared<PreviewCache>();
  http.Get(R"(/api/libraries/([^/]+)/suggestions/([0-9]{1,18}\.[0-9]{1,9})/preview\.png)",
           [cache, find](const httplib::Request& req, httplib::Response& res) {
             const std::string lib_name = req.matches[1], id = req.matches[2];
             const SuggestionLibrary* lib = find(lib_name);
             if (!lib) return reply_error(res, 404, "unknown library '" + lib_name + "'");
             int size = 160;
             if (req.has_param("size")) {
               const std::string v = req.get_param_value("size");
               char* end = nullptr;
               const long n = std::strtol(v.c_str(), &end, 10);
               if (v.empty() || *end || n < 64 || n > 512) return reply_error(res, 400, "?size= must be a whole number from 64 to 512");
               size = static_cast<int>(n);
             }
             try {
               const std::string png = render_preview(*cache, *lib, lib_name, id, size);
               res.set_header("Cache-Control", "max-age=3600");
               res.set_content(png, "image/png");
             } catch (const PreviewError& e) {
               reply_error(res, e.status, e.message);
             }
           });
}

}  // namespace inspire
