// The libraries served and their models: /api/health, /api/libraries, a library's models
// and a model's mesh, and the card previews (server/card_preview.h).
#include "server/server_state.h"

#include <map>

#include "geometry/normalize.h"
#include "server/card_preview.h"
#include "server/mesh_codec.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace inspire {
namespace fs = std::filesystem;
using json = nlohmann::json;

void ServerState::health(httplib::Response& res) {
  std::size_t n;
  {
    std::lock_guard lock(sessions_mu);
    n = sessions.size();
  }
  reply_json(res, 200, {{"ok", true}, {"libraries", libs.size()}, {"watch", watch != nullptr}, {"sessions", n}});
}

void ServerState::list_libraries(httplib::Response& res) {
  json a = json::array();
  for (const auto& l : libs) {
    std::map<std::string, int> classes;
    for (const auto& r : l->sugg->index().models()) classes[r.class_name]++;
    json damaged = json::array();  // models passed over for damaged data, at load or since
    for (const DamagedModel& d : l->sugg->damaged()) damaged.push_back({{"path", d.path}, {"message", d.message}});
    a.push_back({{"name", l->name}, {"models", l->sugg->size()}, {"skipped", l->sugg->skipped()}, {"classes", classes},
                 {"damaged", damaged},
                 {"warm", {{"done", l->warmed.load()}, {"total", l->sugg->size()}, {"active", l->warming.load()}}}});
  }
  reply_json(res, 200, {{"libraries", a}, {"models_per_page", o.models}});
}

void ServerState::list_models(const httplib::Request& req, httplib::Response& res) {
  const Lib& l = lib(req.matches[1]);
  json a = json::array();
  for (int i = 0; i < l.sugg->size(); ++i) {
    const auto& r = l.record(i);
    a.push_back({{"id", r.id}, {"name", fs::path(r.path).filename().string()}, {"class", r.class_name}, {"faces", r.faces}});
  }
  reply_json(res, 200, {{"library", l.name}, {"models", a}});
}

void ServerState::model_mesh(const httplib::Request& req, httplib::Response& res) {
  const Lib& l = lib(req.matches[1]);
  const int i = l.index_of(std::stoll(req.matches[2]));
  Mesh m = *l.source(i);
  apply_transform(m, l.record(i).transform);  // unit cube
  res.set_header("Cache-Control", "max-age=3600");
  res.set_content(encode_mesh(m), "application/octet-stream");
}

void ServerState::register_libraries_routes(httplib::Server& h) {
  register_card_preview_route(h, [this](const std::string& n) -> const SuggestionLibrary* {
    for (const auto& l : libs)
      if (l->name == n) return l->sugg.get();
    return nullptr;
  });
  h.Get("/api/health", [this](const httplib::Request&, httplib::Response& res) { health(res); });
  h.Get("/api/libraries", [this](const httplib::Request&, httplib::Response& res) { list_libraries(res); });
  h.Get(R"(/api/libraries/([^/]+)/models)",
        [this](const httplib::Request& req, httplib::Response& res) { list_models(req, res); });
  h.Get(R"(/api/libraries/([^/]+)/models/(-?[0-9]{1,18})/mesh)",
        [this](const httplib::Request& req, httplib::Response& res) { model_mesh(req, res); });
}

}  // namespace inspire
