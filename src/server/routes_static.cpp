// Everything else: the web UI's static files (and a JSON 404 for unknown API routes).
#include "server/server_state.h"

#include <fstream>

#include "server/static_files.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace inspire {
namespace fs = std::filesystem;
using json = nlohmann::json;

// Everything else: the web UI's static files (and JSON 404 for unknown API routes).
void ServerState::static_file(const httplib::Request& req, httplib::Response& res) {
  if (req.path.rfind("/api/", 0) == 0 || req.path == "/api") throw HttpError(404, "unknown API route " + req.path);
  const auto file = resolve_static_path(web_root, req.path);
  if (!file) throw HttpError(404, "not found");
  std::ifstream f(*file, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(f)), {});
  if (file->filename() == "index.html") res.set_header("Cache-Control", "no-cache");
  res.set_content(bytes, mime_type_for(*file));
}

void ServerState::register_static_routes(httplib::Server& h) {
  h.Get(R"(/.*)", [this](const httplib::Request& req, httplib::Response& res) { static_file(req, res); });
}

}  // namespace inspire
