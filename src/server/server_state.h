// The state `inspire serve` shares between its HTTP handlers (server/server.h): the loaded
// libraries, the sessions, the compute slots, the temp folder; and the handlers themselves, one
// file per resource (server/routes_*.cpp), each registering its routes on the HTTP server.
// Internal to src/server. Thread-safety: the libraries are immutable after the constructor
// (but for their mesh cache, which has its own mutex); `sessions` is guarded by sessions_mu and
// each Session by its own mutex; the handlers run on many threads at once.
#pragma once

#include <nlohmann/json.hpp>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "server/part_ops.h"
#include "server/http_json.h"
#include "server/server.h"
#include "server/session.h"
#include "server/watch_folder.h"
#include "suggest/suggest.h"

namespace httplib {
class Server;
}  // namespace httplib

namespace inspire {

// A file in the server's temp folder, removed on every way out of the scope that made it.
struct TempFile {
  std::filesystem::path path;
  explicit TempFile(std::filesystem::path p) : path(std::move(p)) {}
  ~TempFile() {
    std::error_code ec;
    std::filesystem::remove(path, ec);
  }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
};

// One loaded library; immutable after construction except the mesh cache (own mutex).
struct Lib {
  std::string name;
  std::filesystem::path path;
  std::unique_ptr<SuggestionLibrary> sugg;
  AnalyzeOptions analyze;
  std::map<std::int64_t, int> by_id;  // model id -> index
  mutable std::mutex cache_mu;
  mutable std::map<int, std::shared_ptr<const Mesh>> cache;  // index -> mesh, original units
  std::atomic<int> warmed{0};         // models whose local signatures the warm-up has read (ServerOptions::warm_up_mb)
  std::atomic<bool> warming{false};   // the warm-up has this library still to do

  const ModelRecord& record(int i) const { return sugg->index().models()[static_cast<std::size_t>(i)]; }
  int index_of(std::int64_t id) const {
    auto it = by_id.find(id);
    if (it == by_id.end()) throw HttpError(404, "library '" + name + "' has no model " + std::to_string(id));
    return it->second;
  }
  // The model's source mesh in original units, cached (up to 512). HttpError 410 when the file
  // can no longer be read or changed since it was indexed. Thread-safe.
  std::shared_ptr<const Mesh> source(int i) const;
};

// A suggestion as the API sends it (one card).
nlohmann::json suggestion_json(const Lib& lib, const Suggestion& s);

struct ServerState {
  ServerOptions o;
  std::filesystem::path web_root;
  std::vector<std::unique_ptr<Lib>> libs;
  std::unique_ptr<WatchFolder> watch;
  std::atomic<bool> stopping{false};
  std::mutex sessions_mu;
  std::map<std::string, std::shared_ptr<Session>> sessions;
  std::mutex slot_mu;
  std::condition_variable slot_cv;
  int free_slots = 1;
  std::filesystem::path tmp_dir;
  std::atomic<std::uint64_t> counter{0};

  // One of the o.max_compute compute slots, held for its lifetime (waits for a free one).
  struct Slot {
    ServerState* state;
    explicit Slot(ServerState* s);
    ~Slot();
    Slot(const Slot&) = delete;
    Slot& operator=(const Slot&) = delete;
  };

  // The library of that name; HttpError 404 otherwise.
  const Lib& lib(const std::string& name) const;

  // The session of that id; HttpError 404 otherwise. Thread-safe.
  std::shared_ptr<Session> session(const std::string& id);

  // A new session; the least recently used one goes when there are o.max_sessions. Thread-safe.
  std::shared_ptr<Session> new_session();

  // The part in query units (glue / mirror / remesh applied). Caller holds no lock; inputs are values.
  static PartFinishResult part_world(const SessionPart& p, const Mesh& query);

  static nlohmann::json part_json(const SessionPart& p);

  // Caller holds s.mutex.
  nlohmann::json state_json(const Session& s) const;

  // A new query resets the mock-up, except a watched file saved again (keep_parts): the
  // artist refined the query in their modeler and keeps the parts placed so far.
  void set_query(Session& s, Mesh m, const std::string& name, const std::string& source, bool keep_parts = false);

  // Query + every part, in query units (the "composite" of the paper).
  static Mesh composite(const Mesh& query, const std::vector<SessionPart>& parts);

  // The prepared query of the session's current composite for `lib` (cached per state).
  std::shared_ptr<const SuggestQuery> prepared(Session& s, const Lib& lib);

  // The session's feedback and exclusions for `lib`, at `models` models a page.
  SuggestOptions suggest_options(const Session& s, const Lib& lib, int models) const;

  // routes_libraries.cpp: health, the libraries and their models
  void register_libraries_routes(httplib::Server& h);
  void health(httplib::Response& res);
  void list_libraries(httplib::Response& res);
  void list_models(const httplib::Request& req, httplib::Response& res);
  void model_mesh(const httplib::Request& req, httplib::Response& res);

  // routes_sessions.cpp: sessions, undo / redo, export
  void register_sessions_routes(httplib::Server& h);
  void create_session(httplib::Response& res);
  void get_session(const httplib::Request& req, httplib::Response& res);
  void delete_session(const httplib::Request& req, httplib::Response& res);
  void export_mockup(const httplib::Request& req, httplib::Response& res);
  void undo_redo(const std::string& what, const httplib::Request& req, httplib::Response& res);

  // routes_query.cpp: the query (upload, a library model, a watched file)
  void register_query_routes(httplib::Server& h);
  void post_query(const httplib::Request& req, httplib::Response& res);
  void query_from_library(const httplib::Request& req, httplib::Response& res);
  void query_from_watch(const httplib::Request& req, httplib::Response& res);
  void query_mesh(const httplib::Request& req, httplib::Response& res);
  void upload_query(Session& s, const httplib::Request& req);

  // routes_suggestions.cpp: the suggestion stream, feedback, discard
  void register_suggestions_routes(httplib::Server& h);
  void suggestions(const httplib::Request& req, httplib::Response& res);
  void feedback(const httplib::Request& req, httplib::Response& res);
  void discard_suggestion(const httplib::Request& req, httplib::Response& res);

  // routes_parts.cpp: the parts placed on the query
  void register_parts_routes(httplib::Server& h);
  void add_part(const httplib::Request& req, httplib::Response& res);
  void patch_part(const httplib::Request& req, httplib::Response& res);
  void delete_part(const httplib::Request& req, httplib::Response& res);
  void part_mesh(const httplib::Request& req, httplib::Response& res);

  // routes_watch.cpp: the watched folder
  void register_watch_routes(httplib::Server& h);
  void watch_files(httplib::Response& res);
  void watch_events(httplib::Response& res);

  // routes_static.cpp: the web UI's files
  void register_static_routes(httplib::Server& h);
  void static_file(const httplib::Request& req, httplib::Response& res);
};

}  // namespace inspire
