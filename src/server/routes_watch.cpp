// The watched folder (ServerOptions::watch_folder): its files and a stream of changes.
#include "server/server_state.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace inspire {
namespace fs = std::filesystem;
using json = nlohmann::json;

void ServerState::watch_files(httplib::Response& res) {
  json files = json::array();
  if (watch)
    for (const auto& f : watch->files()) files.push_back({{"name", f.name}, {"version", f.version}, {"size", f.size}});
  reply_json(res, 200, {{"enabled", watch != nullptr}, {"folder", watch ? watch->folder().filename().string() : ""}, {"files", files}});
}

void ServerState::watch_events(httplib::Response& res) {
  if (!watch) throw HttpError(404, "no watched folder (start the server with --watch DIR)");
  res.set_header("Cache-Control", "no-store");
  res.set_chunked_content_provider("text/event-stream", [this](std::size_t, httplib::DataSink& sink) {
    std::uint64_t seen = watch->changes();
    const std::string hello = ": watching\n\n";
    if (!sink.write(hello.data(), hello.size())) return false;
    while (!stopping && !watch->stopped()) {
      const std::uint64_t now = watch->wait_change(seen, std::chrono::milliseconds(1000));
      if (stopping) break;
      std::string msg;
      if (now != seen) {
        seen = now;
        json files = json::array();
        for (const auto& f : watch->files()) files.push_back({{"name", f.name}, {"version", f.version}});
        msg = sse("change", {{"files", files}});
      } else {
        msg = ": keep-alive\n\n";
      }
      if (!sink.is_writable() || !sink.write(msg.data(), msg.size())) return false;
    }
    sink.done();
    return true;
  });
}

void ServerState::register_watch_routes(httplib::Server& h) {
  h.Get("/api/watch", [this](const httplib::Request&, httplib::Response& res) { watch_files(res); });
  h.Get("/api/watch/events", [this](const httplib::Request&, httplib::Response& res) { watch_events(res); });
}

}  // namespace inspire
