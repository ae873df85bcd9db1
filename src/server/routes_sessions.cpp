// Sessions: create, read, delete, undo / redo, and the mock-up's export.
#include "server/server_state.h"

#include <fstream>

#include "core/printable.h"
#include "io/export_mesh.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace inspire {
namespace fs = std::filesystem;
using json = nlohmann::json;

void ServerState::create_session(httplib::Response& res) {
  auto s = new_session();
  std::lock_guard lock(s->mutex);
  reply_json(res, 201, state_json(*s));
}

void ServerState::get_session(const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  std::lock_guard lock(s->mutex);
  s->last_used = std::chrono::steady_clock::now();
  reply_json(res, 200, state_json(*s));
}

void ServerState::delete_session(const httplib::Request& req, httplib::Response& res) {
  session(req.matches[1]);
  std::lock_guard lock(sessions_mu);
  sessions.erase(req.matches[1]);
  reply_json(res, 200, {{"deleted", true}});
}

void ServerState::export_mockup(const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  const std::string format = req.has_param("format") ? ascii_lower(req.get_param_value("format")) : "glb";
  if (format != "glb" && format != "obj" && format != "fbx")
    throw HttpError(400, "unknown export format '" + format + "' (use glb, obj or fbx)");
  std::shared_ptr<const Mesh> query;
  std::vector<SessionPart> parts;
  std::string qname;
  {
    std::lock_guard lock(s->mutex);
    if (!s->query) throw HttpError(409, "nothing to export yet: load a query first");
    query = s->query;
    parts = s->parts;
    qname = s->query_name;
  }
  std::vector<Mesh> worlds;
  for (const auto& p : parts) worlds.push_back(part_world(p, *query).mesh);
  std::vector<ExportPart> ex{{"query", query.get(), Vec3(0.2f, 0.75f, 0.3f)}};
  for (std::size_t k = 0; k < parts.size(); ++k)
    ex.push_back({"part" + std::to_string(parts[k].id) + "_" + parts[k].library + "_" + parts[k].suggestion, &worlds[k],
                  Vec3(0.25f, 0.45f, 0.95f)});
  const fs::path dir = tmp_dir / ("export-" + std::to_string(++counter));
  fs::create_directories(dir);
  const fs::path file = dir / ("mockup." + format);
  std::string bytes;
  try {
    export_meshes(ex, file);
    std::ifstream f(file, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), {});
  } catch (...) {
    std::error_code ec;
    fs::remove_all(dir, ec);
    throw;
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  std::string stem = fs::path(qname).stem().string();
  std::erase_if(stem, [](char c) { return !(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_'); });
  if (stem.empty()) stem = "query";
  res.set_header("Content-Disposition", "attachment; filename=\"" + stem + "-mockup." + format + "\"");
  res.set_content(bytes, format == "glb" ? "model/gltf-binary" : format == "obj" ? "text/plain" : "application/octet-stream");
}

void ServerState::undo_redo(const std::string& what, const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  std::lock_guard lock(s->mutex);
  const bool ok = what == "undo" ? s->undo_step() : s->redo_step();
  if (!ok) throw HttpError(409, "nothing to " + what);
  reply_json(res, 200, state_json(*s));
}

void ServerState::register_sessions_routes(httplib::Server& h) {
  for (const std::string what : {"undo", "redo"})
    h.Post(R"(/api/sessions/([0-9a-f]{32})/)" + what,
           [this, what](const httplib::Request& req, httplib::Response& res) { undo_redo(what, req, res); });
  h.Post("/api/sessions", [this](const httplib::Request&, httplib::Response& res) { create_session(res); });
  h.Get(R"(/api/sessions/([0-9a-f]{32}))",
        [this](const httplib::Request& req, httplib::Response& res) { get_session(req, res); });
  h.Delete(R"(/api/sessions/([0-9a-f]{32}))",
           [this](const httplib::Request& req, httplib::Response& res) { delete_session(req, res); });
  h.Get(R"(/api/sessions/([0-9a-f]{32})/export)",
        [this](const httplib::Request& req, httplib::Response& res) { export_mockup(req, res); });
}

}  // namespace inspire
