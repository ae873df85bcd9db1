#include "server/server.h"

#include <nlohmann/json.hpp>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>

#include "assembly/similarity.h"
#include "core/error.h"
#include "core/printable.h"
#include "geometry/normalize.h"
#include "io/export_mesh.h"
#include "io/load_mesh.h"
#include "server/access_guard.h"
#include "server/card_preview.h"
#include "server/mesh_codec.h"
#include "server/part_ops.h"
#include "server/session.h"
#include "server/static_files.h"
#include "server/watch_folder.h"
#include "suggest/suggest.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

#include "server/bounded_http.h"

namespace inspire {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

// A request that cannot be served: becomes a JSON error with this status.
struct HttpError : std::runtime_error {
  int status;
  HttpError(int s, const std::string& m) : std::runtime_error(m), status(s) {}
};

// The client went away while an event stream was being written.
struct StreamClosed {};

void reply_json(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(json_text(body), "application/json");
}

void reply_error(httplib::Response& res, int status, const std::string& message) {
  reply_json(res, status, json{{"error", message}, {"status", status}});
}

json body_object(const httplib::Request& req) {
  if (req.body.empty()) throw HttpError(400, "the request needs a JSON object body");
  json j = json::parse(req.body, nullptr, false);
  if (j.is_discarded()) throw HttpError(400, "the request body is not valid JSON");
  if (!j.is_object()) throw HttpError(400, "the request body must be a JSON object");
  return j;
}

std::string need_string(const json& j, const char* key) {
  auto it = j.find(key);
  if (it == j.end()) throw HttpError(400, std::string("missing field '") + key + "'");
  if (!it->is_string()) throw HttpError(400, std::string("field '") + key + "' must be a string");
  std::string s = it->get<std::string>();
  if (s.empty() || s.size() > 256) throw HttpError(400, std::string("field '") + key + "' must be 1 to 256 characters");
  return s;
}

std::optional<bool> opt_bool(const json& j, const char* key) {
  auto it = j.find(key);
  if (it == j.end()) return std::nullopt;
  if (!it->is_boolean()) throw HttpError(400, std::string("field '") + key + "' must be true or false");
  return it->get<bool>();
}

// 16 numbers, column-major (three.js Matrix4.elements): a similarity as decompose_similarity
// accepts it at its default tolerance, the CLI's --transform rule (the UI's matrices, from the
// gizmo's position, quaternion and uniform scale, carry float noise only: |R^T R - I| <= 3e-7
// over 60,000 simulated edits, last row exact), scaling by 1e-3 to 1e3.
Eigen::Matrix4f parse_transform_json(const json& j) {
  if (!j.is_array() || j.size() != 16) throw HttpError(400, "field 'transform' must be an array of 16 numbers (column-major)");
  Eigen::Matrix4f m;
  for (int k = 0; k < 16; ++k) {
    if (!j[static_cast<std::size_t>(k)].is_number()) throw HttpError(400, "field 'transform' must contain only numbers");
    const double v = j[static_cast<std::size_t>(k)].get<double>();
    if (!std::isfinite(v) || std::abs(v) > 1e7) throw HttpError(400, "field 'transform' has a non-finite or huge entry");
    m(k % 4, k / 4) = static_cast<float>(v);
  }
  float scale = 1;
  try {
    scale = decompose_similarity(m, "field 'transform'").scale;
  } catch (const InputError& e) {
    throw HttpError(400, e.what());
  }
  if (scale < 1e-3f || scale > 1e3f) throw HttpError(400, "field 'transform' scales the part by more than 1000x");
  return m;
}

json transform_json(const Eigen::Matrix4f& m) {
  json a = json::array();
  for (int k = 0; k < 16; ++k) a.push_back(m(k % 4, k / 4));
  return a;
}

std::string random_id() {
  static std::mutex mu;
  static std::random_device rd;
  static std::mt19937_64 rng((static_cast<std::uint64_t>(rd()) << 32) ^ rd());
  std::lock_guard lock(mu);
  char buf[33];
  std::snprintf(buf, sizeof buf, "%016llx%016llx", static_cast<unsigned long long>(rng()),
                static_cast<unsigned long long>(rng()));
  return buf;
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string sse(const std::string& event, const json& data) {
  return "event: " + event + "\ndata: " + json_text(data) + "\n\n";
}

// A file in the server's temp folder, removed on every way out of the scope that made it.
struct TempFile {
  fs::path path;
  explicit TempFile(fs::path p) : path(std::move(p)) {}
  ~TempFile() {
    std::error_code ec;
    fs::remove(path, ec);
  }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
};

// One loaded library; immutable after construction except the mesh cache (own mutex).
struct Lib {
  std::string name;
  fs::path path;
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
  std::shared_ptr<const Mesh> source(int i) const {
    {
      std::lock_guard lock(cache_mu);
      auto it = cache.find(i);
      if (it != cache.end()) return it->second;
    }
    const ModelRecord& rec = record(i);
    Mesh m;
    try {
      m = load_mesh(rec.path).mesh;
    } catch (const InputError&) {
      throw HttpError(410, "model " + std::to_string(rec.id) + " of library '" + name + "': its source file can no longer be read");
    }
    if (m.num_faces() != rec.faces)
      throw HttpError(410, "model " + std::to_string(rec.id) + " of library '" + name +
                               "': its file changed since it was indexed; run `inspire index` again");
    auto p = std::make_shared<const Mesh>(std::move(m));
    std::lock_guard lock(cache_mu);
    if (cache.size() > 512) cache.clear();
    cache[i] = p;
    return p;
  }
};

json suggestion_json(const Lib& lib, const Suggestion& s) {
  const ModelRecord& rec = lib.record(s.model_index);
  return json{{"library", lib.name},
              {"id", s.id},
              {"key", lib.name + "|" + s.id},
              {"model_id", s.model_id},
              {"model_name", fs::path(rec.path).filename().string()},
              {"class", rec.class_name},
              {"segment", s.segment},
              {"score", s.score},
              {"novelty", s.novelty},
              {"rank_score", s.rank_score},
              {"retrieval_similarity", s.retrieval_similarity},
              {"model_rank", s.model_rank},
              {"share", s.share},
              {"faces", s.faces}};
}

}  // namespace

struct Server::Impl {
  ServerOptions o;
  fs::path web_root;
  std::vector<std::unique_ptr<Lib>> libs;
  std::unique_ptr<WatchFolder> watch;
  std::unique_ptr<AccessGuard> guard;       // set before serving, then read-only
  std::unique_ptr<BoundedHttpServer> http;
  std::thread thread;
  std::thread warm_thread;  // ServerOptions::warm_up_mb: library after library, until done, over budget or stopping
  int bound_port = 0;
  std::atomic<bool> stopping{false};
  std::atomic<bool> started{false};
  std::mutex sessions_mu;
  std::map<std::string, std::shared_ptr<Session>> sessions;
  std::mutex slot_mu;
  std::condition_variable slot_cv;
  int free_slots = 1;
  fs::path tmp_dir;
  std::atomic<std::uint64_t> counter{0};
  std::mutex done_mu;
  std::condition_variable done_cv;
  bool done = false;

  // ---- lookups ----
  const Lib& lib(const std::string& name) const {
    for (const auto& l : libs)
      if (l->name == name) return *l;
    throw HttpError(404, "unknown library '" + name + "'");
  }
  std::shared_ptr<Session> session(const std::string& id) {
    std::lock_guard lock(sessions_mu);
    auto it = sessions.find(id);
    if (it == sessions.end()) throw HttpError(404, "unknown session '" + id + "' (it may have expired; reload the page)");
    return it->second;
  }
  std::shared_ptr<Session> new_session() {
    auto s = std::make_shared<Session>(random_id());
    std::lock_guard lock(sessions_mu);
    while (static_cast<int>(sessions.size()) >= o.max_sessions) {
      auto oldest = sessions.begin();
      for (auto it = sessions.begin(); it != sessions.end(); ++it) {
        std::lock_guard a(it->second->mutex);
        if (it->second->last_used < oldest->second->last_used) oldest = it;
      }
      sessions.erase(oldest);
    }
    sessions[s->id] = s;
    return s;
  }

  // ---- compute slots ----
  struct Slot {
    Impl* impl;
    explicit Slot(Impl* i) : impl(i) {
      std::unique_lock lock(impl->slot_mu);
      impl->slot_cv.wait(lock, [&] { return impl->free_slots > 0; });
      --impl->free_slots;
    }
    ~Slot() {
      {
        std::lock_guard lock(impl->slot_mu);
        ++impl->free_slots;
      }
      impl->slot_cv.notify_one();
    }
  };

  // ---- session state ----
  // The part in query units (glue / mirror / remesh applied). Caller holds no lock; inputs are values.
  static PartFinishResult part_world(const SessionPart& p, const Mesh& query) {
    PartFinishOptions fo;
    fo.glue = p.glue, fo.mirror = p.mirror, fo.remesh = p.remesh;
    return finish_part(transformed_mesh(*p.local, p.transform), query, fo);
  }

  static json part_json(const SessionPart& p) {
    return json{{"id", p.id},         {"library", p.library}, {"suggestion", p.suggestion}, {"label", p.label},
                {"transform", transform_json(p.transform)}, {"glue", p.glue}, {"mirror", p.mirror},
                {"remesh", p.remesh}, {"version", p.version}, {"placement", p.placement},
                {"faces", p.local->num_faces()}};
  }

  // Caller holds s.mutex.
  json state_json(const Session& s) const {
    json parts = json::array();
    for (const auto& p : s.parts) parts.push_back(part_json(p));
    json q = nullptr;
    if (s.query)
      q = json{{"name", s.query_name}, {"source", s.query_source}, {"version", s.query_version},
               {"faces", s.query->num_faces()}, {"vertices", s.query->num_vertices()}};
    json fb = json::object();
    for (const auto& l : libs) {
      auto m = s.more_like.find(l->name);
      auto f = s.fewer_like.find(l->name);
      fb[l->name] = {{"more", m == s.more_like.end() ? json::array() : json(m->second)},
                     {"fewer", f == s.fewer_like.end() ? json::array() : json(f->second)}};
    }
    return json{{"session", s.id},         {"query", q},       {"parts", parts}, {"can_undo", !s.undo.empty()},
                {"can_redo", !s.redo.empty()}, {"follow", s.follow}, {"feedback", fb}, {"version", s.state_version}};
  }

  // A new query resets the mock-up, except a watched file saved again (keep_parts): the
  // artist refined the query in their modeler and keeps the parts placed so far.
  void set_query(Session& s, Mesh m, const std::string& name, const std::string& source, bool keep_parts = false) {
    std::lock_guard lock(s.mutex);
    s.query = std::make_shared<const Mesh>(std::move(m));
    s.query_name = name;
    s.query_source = source;
    s.exclude_library.clear();
    s.exclude_model = -1;
    if (source != "watch") s.follow.clear();
    if (keep_parts) {
      ++s.query_version;
      ++s.state_version;
    } else {
      s.reset_for_query();
    }
  }

  // Query + every part, in query units (the "composite" of the paper).
  static Mesh composite(const Mesh& query, const std::vector<SessionPart>& parts) {
    std::vector<Mesh> worlds;
    worlds.reserve(parts.size());
    for (const auto& p : parts) worlds.push_back(part_world(p, query).mesh);
    std::vector<const Mesh*> all{&query};
    std::vector<std::string> names{"query"};
    for (std::size_t k = 0; k < worlds.size(); ++k) all.push_back(&worlds[k]), names.push_back("part" + std::to_string(parts[k].id));
    return concat_meshes(all, names);
  }

  // The prepared query of the session's current composite for `lib` (cached per state).
  std::shared_ptr<const SuggestQuery> prepared(Session& s, const Lib& lib) {
    std::shared_ptr<const Mesh> query;
    std::vector<SessionPart> parts;
    int version;
    const int count = lib.analyze.sampling.count;
    {
      std::lock_guard lock(s.mutex);
      if (!s.query) throw HttpError(409, "no query yet: drop a mesh file or pick a library model first");
      if (s.analysis_version == s.state_version) {
        auto it = s.analysis.find(count);
        if (it != s.analysis.end()) return it->second;
      }
      query = s.query;
      parts = s.parts;
      version = s.state_version;
    }
    const Mesh comp = parts.empty() ? *query : composite(*query, parts);
    SuggestOptions so;
    auto q = std::make_shared<const SuggestQuery>(prepare_query(analyze_mesh(comp, lib.analyze), so));
    std::lock_guard lock(s.mutex);
    if (s.state_version == version) {
      if (s.analysis_version != version) s.analysis.clear();
      s.analysis_version = version;
      s.analysis[count] = q;
    }
    return q;
  }

  SuggestOptions suggest_options(const Session& s, const Lib& lib, int models) const {
    SuggestOptions so;
    so.models = models;
    if (auto it = s.more_like.find(lib.name); it != s.more_like.end()) so.more_like = it->second;
    if (auto it = s.fewer_like.find(lib.name); it != s.fewer_like.end()) so.fewer_like = it->second;
    if (s.exclude_library == lib.name) so.exclude_model = s.exclude_model;
    return so;
  }

  // ---- handlers ----
  void routes();
  void guard_and_errors();
  void upload_query(Session& s, const httplib::Request& req);
  void handle_suggestions(const httplib::Request& req, httplib::Response& res);
};

void Server::Impl::routes() {
  auto& h = *http;
  register_card_preview_route(h, [this](const std::string& n) -> const SuggestionLibrary* {
    for (const auto& l : libs)
      if (l->name == n) return l->sugg.get();
    return nullptr;
  });

  h.Get("/api/health", [this](const httplib::Request&, httplib::Response& res) {
    std::size_t n;
    {
      std::lock_guard lock(sessions_mu);
      n = sessions.size();
    }
    reply_json(res, 200, {{"ok", true}, {"libraries", libs.size()}, {"watch", watch != nullptr}, {"sessions", n}});
  });

  h.Get("/api/libraries", [this](const httplib::Request&, httplib::Response& res) {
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
  });

  h.Get(R"(/api/libraries/([^/]+)/models)", [this](const httplib::Request& req, httplib::Response& res) {
    const Lib& l = lib(req.matches[1]);
    json a = json::array();
    for (int i = 0; i < l.sugg->size(); ++i) {
      const auto& r = l.record(i);
      a.push_back({{"id", r.id}, {"name", fs::path(r.path).filename().string()}, {"class", r.class_name}, {"faces", r.faces}});
    }
    reply_json(res, 200, {{"library", l.name}, {"models", a}});
  });

  h.Get(R"(/api/libraries/([^/]+)/models/(-?[0-9]{1,18})/mesh)", [this](const httplib::Request& req, httplib::Response& res) {
    const Lib& l = lib(req.matches[1]);
    const int i = l.index_of(std::stoll(req.matches[2]));
    Mesh m = *l.source(i);
    apply_transform(m, l.record(i).transform);  // unit cube
    res.set_header("Cache-Control", "max-age=3600");
    res.set_content(encode_mesh(m), "application/octet-stream");
  });

  h.Post("/api/sessions", [this](const httplib::Request&, httplib::Response& res) {
    auto s = new_session();
    std::lock_guard lock(s->mutex);
    reply_json(res, 201, state_json(*s));
  });

  h.Get(R"(/api/sessions/([0-9a-f]{32}))", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    std::lock_guard lock(s->mutex);
    s->last_used = std::chrono::steady_clock::now();
    reply_json(res, 200, state_json(*s));
  });

  h.Delete(R"(/api/sessions/([0-9a-f]{32}))", [this](const httplib::Request& req, httplib::Response& res) {
    session(req.matches[1]);
    std::lock_guard lock(sessions_mu);
    sessions.erase(req.matches[1]);
    reply_json(res, 200, {{"deleted", true}});
  });

  // Query upload: the file's bytes as the body, its name in ?name= (the extension picks the reader).
  h.Post(R"(/api/sessions/([0-9a-f]{32})/query)", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    upload_query(*s, req);
    std::lock_guard lock(s->mutex);
    reply_json(res, 200, state_json(*s));
  });

  h.Post(R"(/api/sessions/([0-9a-f]{32})/query/library)", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    const json b = body_object(req);
    const Lib& l = lib(need_string(b, "library"));
    auto it = b.find("model");
    if (it == b.end() || !it->is_number_integer()) throw HttpError(400, "field 'model' must be a model id (integer)");
    const int i = l.index_of(it->get<std::int64_t>());
    set_query(*s, *l.source(i), fs::path(l.record(i).path).filename().string(), "library");
    std::lock_guard lock(s->mutex);
    s->exclude_library = l.name;
    s->exclude_model = l.record(i).id;
    reply_json(res, 200, state_json(*s));
  });

  h.Post(R"(/api/sessions/([0-9a-f]{32})/query/watch)", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    if (!watch) throw HttpError(404, "no watched folder (start the server with --watch DIR)");
    const json b = body_object(req);
    const std::string name = need_string(b, "name");
    const auto path = watch->path_of(name);
    if (!path) throw HttpError(404, "'" + name + "' is not a mesh file in the watched folder");
    Mesh m;
    try {
      m = load_mesh(*path).mesh;
    } catch (const InputError& e) {
      std::string msg = e.what();
      const std::string full = path->string();
      for (std::size_t p; (p = msg.find(full)) != std::string::npos;) msg.replace(p, full.size(), name);
      throw HttpError(422, "could not read '" + name + "' as a mesh: " + msg);
    }
    bool same;
    {
      std::lock_guard lock(s->mutex);
      same = s->follow == name && s->query;
    }
    set_query(*s, std::move(m), name, "watch", same);
    std::lock_guard lock(s->mutex);
    s->follow = name;
    reply_json(res, 200, state_json(*s));
  });

  h.Get(R"(/api/sessions/([0-9a-f]{32})/query/mesh)", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    std::shared_ptr<const Mesh> q;
    {
      std::lock_guard lock(s->mutex);
      q = s->query;
    }
    if (!q) throw HttpError(409, "no query yet");
    res.set_content(encode_mesh(*q), "application/octet-stream");
  });

  h.Get(R"(/api/sessions/([0-9a-f]{32})/suggestions)",
        [this](const httplib::Request& req, httplib::Response& res) { handle_suggestions(req, res); });

  h.Post(R"(/api/sessions/([0-9a-f]{32})/feedback)", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    const json b = body_object(req);
    const Lib& l = lib(need_string(b, "library"));
    const std::string id = need_string(b, "id"), kind = need_string(b, "kind");
    if (kind != "more" && kind != "fewer" && kind != "clear")
      throw HttpError(400, "field 'kind' must be \"more\", \"fewer\" or \"clear\"");
    try {
      parse_suggestion_id(id, *l.sugg);
    } catch (const InputError& e) {
      throw HttpError(404, e.what());
    }
    std::lock_guard lock(s->mutex);
    auto& more = s->more_like[l.name];
    auto& fewer = s->fewer_like[l.name];
    std::erase(more, id);
    std::erase(fewer, id);
    if (kind == "more") more.push_back(id);
    if (kind == "fewer") fewer.push_back(id);
    reply_json(res, 200, state_json(*s));
  });

  // Discard a suggestion; the reply carries its replacement from the next lower-ranked model.
  h.Post(R"(/api/sessions/([0-9a-f]{32})/suggestions/discard)", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    const json b = body_object(req);
    const Lib& l = lib(need_string(b, "library"));
    const std::string id = need_string(b, "id");
    try {
      parse_suggestion_id(id, *l.sugg);
    } catch (const InputError& e) {
      throw HttpError(404, e.what());
    }
    SuggestOptions so;
    int max_shown_rank = 0;
    {
      std::lock_guard lock(s->mutex);
      if (!s->query) throw HttpError(409, "no query yet");
      s->discarded.insert(l.name + "|" + id);
      int discarded_here = 0;
      for (const auto& k : s->discarded) discarded_here += k.rfind(l.name + "|", 0) == 0;
      so = suggest_options(*s, l, std::max(1, s->giving[l.name]) + discarded_here);
    }
    SuggestResult r;
    {
      Slot slot(this);
      const auto q = prepared(*s, l);
      r = suggest(*q, *l.sugg, so);
    }
    std::lock_guard lock(s->mutex);
    for (const auto& k : s->shown)
      if (k.rfind(l.name + "|", 0) == 0)
        for (const auto& sg : r.suggestions)
          if (l.name + "|" + sg.id == k) max_shown_rank = std::max(max_shown_rank, sg.model_rank);
    const Suggestion* pick = nullptr;
    for (const auto& sg : r.suggestions) {
      const std::string key = l.name + "|" + sg.id;
      if (s->shown.count(key) || s->discarded.count(key)) continue;
      const bool lower = sg.model_rank > max_shown_rank;
      if (!pick || (lower && (pick->model_rank <= max_shown_rank || sg.model_rank < pick->model_rank))) pick = &sg;
    }
    json out = {{"discarded", {{"library", l.name}, {"id", id}}}, {"replacement", nullptr}};
    if (pick) {
      s->shown.insert(l.name + "|" + pick->id);
      out["replacement"] = suggestion_json(l, *pick);
    }
    reply_json(res, 200, out);
  });

  h.Post(R"(/api/sessions/([0-9a-f]{32})/parts)", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    const json b = body_object(req);
    const Lib& l = lib(need_string(b, "library"));
    const std::string id = need_string(b, "suggestion");
    std::pair<int, int> ms;
    try {
      ms = parse_suggestion_id(id, *l.sugg);
    } catch (const InputError& e) {
      throw HttpError(404, e.what());
    }
    std::shared_ptr<const Mesh> query;
    std::vector<SessionPart> parts;
    {
      std::lock_guard lock(s->mutex);
      if (!s->query) throw HttpError(409, "no query yet: load one before adding parts");
      query = s->query;
      parts = s->parts;
    }
    const SuggestionModel& sm = l.sugg->model(ms.first);
    std::vector<int> faces;
    for (int f = 0; f < static_cast<int>(sm.face_segment.size()); ++f)
      if (sm.face_segment[static_cast<std::size_t>(f)] == ms.second) faces.push_back(f);
    const auto src = l.source(ms.first);
    const Mesh comp = parts.empty() ? *query : composite(*query, parts);
    PartPlacementInput pin;
    pin.query = &comp;
    pin.query_to_unit = unit_cube_transform(comp);
    pin.source = src.get();
    pin.source_samples = &sm.samples;
    pin.source_to_unit = l.record(ms.first).transform;
    pin.faces = faces;
    const PartPlacementResult placed = place_part(pin);
    Mesh world = transformed_mesh(extract_faces(*src, faces), placed.source_to_query);
    const Vec3 c = world.V.colwise().mean();
    for (int i = 0; i < world.num_vertices(); ++i) world.V.row(i) -= c.transpose();
    SessionPart p;
    p.library = l.name;
    p.suggestion = id;
    p.label = l.record(ms.first).class_name + " " + fs::path(l.record(ms.first).path).filename().string() + ", segment " +
              std::to_string(ms.second);
    p.local = std::make_shared<const Mesh>(std::move(world));
    p.transform.topRightCorner<3, 1>() = c;
    p.placement = placed.method;
    std::lock_guard lock(s->mutex);
    s->checkpoint();
    p.id = s->next_part_id++;
    s->parts.push_back(p);
    json out = state_json(*s);
    out["part"] = part_json(p);
    reply_json(res, 201, out);
  });

  h.Patch(R"(/api/sessions/([0-9a-f]{32})/parts/([0-9]{1,9}))", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    const int pid = std::stoi(req.matches[2]);
    const json b = body_object(req);
    std::optional<Eigen::Matrix4f> t;
    if (b.contains("transform")) t = parse_transform_json(b["transform"]);
    const auto glue = opt_bool(b, "glue"), mirror = opt_bool(b, "mirror"), remesh = opt_bool(b, "remesh");
    for (const auto& [k, v] : b.items())
      if (k != "transform" && k != "glue" && k != "mirror" && k != "remesh")
        throw HttpError(400, "unknown field '" + k + "' (use transform, glue, mirror, remesh)");
    std::lock_guard lock(s->mutex);
    auto it = std::find_if(s->parts.begin(), s->parts.end(), [&](const SessionPart& p) { return p.id == pid; });
    if (it == s->parts.end()) throw HttpError(404, "this session has no part " + std::to_string(pid));
    const std::size_t at = static_cast<std::size_t>(it - s->parts.begin());
    s->checkpoint();
    SessionPart& p = s->parts[at];
    if (t) p.transform = *t;
    if (glue) p.glue = *glue;
    if (mirror) p.mirror = *mirror;
    if (remesh) p.remesh = *remesh;
    p.version++;
    json out = state_json(*s);
    out["part"] = part_json(p);
    reply_json(res, 200, out);
  });

  h.Delete(R"(/api/sessions/([0-9a-f]{32})/parts/([0-9]{1,9}))", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    const int pid = std::stoi(req.matches[2]);
    std::lock_guard lock(s->mutex);
    auto it = std::find_if(s->parts.begin(), s->parts.end(), [&](const SessionPart& p) { return p.id == pid; });
    if (it == s->parts.end()) throw HttpError(404, "this session has no part " + std::to_string(pid));
    const std::size_t at = static_cast<std::size_t>(it - s->parts.begin());
    s->checkpoint();
    s->parts.erase(s->parts.begin() + static_cast<std::ptrdiff_t>(at));
    reply_json(res, 200, state_json(*s));
  });

  // The part's mesh in its local frame (apply the part's transform to place it), glue and
  // mirror applied.
  h.Get(R"(/api/sessions/([0-9a-f]{32})/parts/([0-9]{1,9})/mesh)", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    const int pid = std::stoi(req.matches[2]);
    SessionPart p;
    std::shared_ptr<const Mesh> query;
    std::vector<SessionPart> others;
    {
      std::lock_guard lock(s->mutex);
      auto it = std::find_if(s->parts.begin(), s->parts.end(), [&](const SessionPart& x) { return x.id == pid; });
      if (it == s->parts.end()) throw HttpError(404, "this session has no part " + std::to_string(pid));
      p = *it;
      query = s->query;
    }
    const PartFinishResult w = part_world(p, *query);
    const Eigen::Matrix4f inv = p.transform.inverse();
    res.set_header("X-Part-Version", std::to_string(p.version));
    std::string notes;
    for (const auto& n : w.notes) notes += (notes.empty() ? "" : "; ") + n;
    if (!notes.empty()) res.set_header("X-Part-Notes", notes);
    res.set_content(encode_mesh(transformed_mesh(w.mesh, inv)), "application/octet-stream");
  });

  for (const char* op : {"undo", "redo"}) {
    const std::string what = op;
    h.Post(R"(/api/sessions/([0-9a-f]{32})/)" + what, [this, what](const httplib::Request& req, httplib::Response& res) {
      auto s = session(req.matches[1]);
      std::lock_guard lock(s->mutex);
      const bool ok = what == "undo" ? s->undo_step() : s->redo_step();
      if (!ok) throw HttpError(409, "nothing to " + what);
      reply_json(res, 200, state_json(*s));
    });
  }

  h.Get(R"(/api/sessions/([0-9a-f]{32})/export)", [this](const httplib::Request& req, httplib::Response& res) {
    auto s = session(req.matches[1]);
    const std::string format = req.has_param("format") ? lower(req.get_param_value("format")) : "glb";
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
  });

  h.Get("/api/watch", [this](const httplib::Request&, httplib::Response& res) {
    json files = json::array();
    if (watch)
      for (const auto& f : watch->files()) files.push_back({{"name", f.name}, {"version", f.version}, {"size", f.size}});
    reply_json(res, 200, {{"enabled", watch != nullptr}, {"folder", watch ? watch->folder().filename().string() : ""}, {"files", files}});
  });

  h.Get("/api/watch/events", [this](const httplib::Request&, httplib::Response& res) {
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
  });

  // Everything else: the web UI's static files (and JSON 404 for unknown API routes).
  h.Get(R"(/.*)", [this](const httplib::Request& req, httplib::Response& res) {
    if (req.path.rfind("/api/", 0) == 0 || req.path == "/api") throw HttpError(404, "unknown API route " + req.path);
    const auto file = resolve_static_path(web_root, req.path);
    if (!file) throw HttpError(404, "not found");
    std::ifstream f(*file, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(f)), {});
    if (file->filename() == "index.html") res.set_header("Cache-Control", "no-cache");
    res.set_content(bytes, mime_type_for(*file));
  });
}

// The uploaded bytes go to a temp file (removed whatever happens) and are read as the file
// alone (no companion files: an upload opens nothing but itself). A file the parser refuses,
// or that crashes it (load_mesh runs it in a worker process), is 422 with its message.
void Server::Impl::upload_query(Session& s, const httplib::Request& req) {
  const std::string name = req.get_param_value("name");
  if (name.empty()) throw HttpError(400, "missing ?name= (the uploaded file's name, e.g. hull.obj)");
  if (name.size() > 200) throw HttpError(400, "the file name is too long");
  const std::string ext = lower(fs::path(name).extension().string());
  static const std::set<std::string> allowed = {".obj", ".fbx", ".glb", ".ply", ".stl", ".off", ".dae", ".3ds"};
  if (!allowed.count(ext))
    throw HttpError(415, "'" + name + "' is not a mesh file this tool reads (use OBJ, FBX, GLB, PLY, STL, OFF, DAE or 3DS" +
                             (ext == ".gltf" ? "; export glTF as a single .glb file" : "") + ")");
  if (req.body.empty()) throw HttpError(400, "'" + name + "' is empty");
  const TempFile tmp(tmp_dir / ("upload-" + std::to_string(++counter) + ext));
  {
    std::ofstream f(tmp.path, std::ios::binary);
    f.write(req.body.data(), static_cast<std::streamsize>(req.body.size()));
    if (!f) throw HttpError(500, "cannot store the upload on the server");
  }
  LoadMeshOptions lo;
  lo.companions = CompanionFiles::kNone;
  Mesh m;
  try {
    m = load_mesh(tmp.path, lo).mesh;
  } catch (const InputError& e) {
    std::string msg = e.what();
    const std::string full = tmp.path.string();
    for (std::size_t p; (p = msg.find(full)) != std::string::npos;) msg.replace(p, full.size(), name);
    throw HttpError(422, "could not read '" + name + "' as a mesh: " + msg);
  }
  set_query(s, std::move(m), fs::path(name).filename().string(), "upload");
}

// Access (server/access_guard.h) before any route; JSON bodies for every error.
void Server::Impl::guard_and_errors() {
  auto& h = *http;
  h.set_request_guard([this](const httplib::Request& req, httplib::Response& res) {
    const AccessVerdict v = guard->check(req);
    if (v.allowed()) return httplib::Server::HandlerResponse::Unhandled;
    if (v.status == 303) {
      res.status = 303;
      res.set_header("Location", v.location);
      res.set_header("Set-Cookie", v.set_cookie);
      res.set_header("Cache-Control", "no-store");
    } else {
      reply_error(res, v.status, v.message);
    }
    return httplib::Server::HandlerResponse::Handled;
  });
  // No CORS header anywhere; no framing by other pages; the token in a URL is not passed on.
  h.set_default_headers({{"Referrer-Policy", "no-referrer"}, {"X-Content-Type-Options", "nosniff"},
                         {"X-Frame-Options", "DENY"}, {"Content-Security-Policy", "frame-ancestors 'none'"}});

  h.set_exception_handler([this](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
    try {
      std::rethrow_exception(ep);
    } catch (const HttpError& e) {
      reply_error(res, e.status, e.what());
    } catch (const InputError& e) {
      reply_error(res, 400, e.what());
    } catch (const std::exception& e) {
      if (!o.quiet) std::fprintf(stderr, "serve: internal error on %s %s: %s\n", printable(req.method, 16).c_str(),
                                 printable(req.path, 300).c_str(), printable(e.what()).c_str());
      reply_error(res, 500, std::string("internal error: ") + e.what());
    } catch (...) {
      reply_error(res, 500, "internal error");
    }
  });

  h.set_error_handler(httplib::Server::HandlerWithResponse([this](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
    std::string msg = "request failed";
    if (res.status == 404) msg = "not found";
    if (res.status == 405) msg = "method not allowed";
    if (res.status == 413)
      msg = req.get_header_value("Content-Type").find("x-www-form-urlencoded") != std::string::npos
                ? "form-encoded bodies are limited to 8 KB; send the file as application/octet-stream"
                : "the upload is too large (limit " + std::to_string(o.max_upload_bytes >> 20) + " MB); decimate the mesh or split it";
    if (res.status == 411) msg = "send the body with a Content-Length (chunked bodies are not read)";
    if (res.status == 400) msg = "malformed request";
    if (res.status == 414) msg = "the request URI is too long";
    reply_error(res, res.status, msg);
    return httplib::Server::HandlerResponse::Handled;
  }));

  if (!o.quiet)
    h.set_logger([](const httplib::Request& req, const httplib::Response& res) {
      if (res.status >= 400) std::fprintf(stderr, "serve: %d %s %s\n", res.status, printable(req.method, 16).c_str(), printable(req.path, 300).c_str());
    });
}

void Server::Impl::handle_suggestions(const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  // Which libraries: ?libraries=a,b (default: all).
  std::vector<const Lib*> chosen;
  if (req.has_param("libraries") && !req.get_param_value("libraries").empty()) {
    std::stringstream ss(req.get_param_value("libraries"));
    for (std::string name; std::getline(ss, name, ',');)
      if (!name.empty()) {
        const Lib* l = &lib(name);
        if (std::find(chosen.begin(), chosen.end(), l) == chosen.end()) chosen.push_back(l);
      }
  } else {
    for (const auto& l : libs) chosen.push_back(l.get());
  }
  if (chosen.empty()) throw HttpError(400, "no library chosen");
  int models = o.models;
  if (req.has_param("models")) {
    const std::string v = req.get_param_value("models");
    char* end = nullptr;
    const long n = std::strtol(v.c_str(), &end, 10);
    if (v.empty() || *end || n < 1 || n > 60) throw HttpError(400, "?models= must be a whole number from 1 to 60");
    models = static_cast<int>(n);
  }
  std::vector<SuggestOptions> opts;
  int batch;
  {
    std::lock_guard lock(s->mutex);
    if (!s->query) throw HttpError(409, "no query yet: drop a mesh file or pick a library model first");
    for (const Lib* l : chosen) opts.push_back(suggest_options(*s, *l, models));
    batch = ++s->batch;
    s->last_used = std::chrono::steady_clock::now();
  }
  res.set_header("Cache-Control", "no-store");
  res.set_header("X-Accel-Buffering", "no");
  res.set_chunked_content_provider("text/event-stream", [this, s, chosen, opts, batch, models](std::size_t, httplib::DataSink& sink) {
    auto write = [&](const std::string& ev, const json& data) {
      const std::string msg = sse(ev, data);
      if (stopping || !sink.write(msg.data(), msg.size())) throw StreamClosed{};
    };
    try {
      json names = json::array();
      for (const Lib* l : chosen) names.push_back(l->name);
      write("start", {{"batch", batch}, {"libraries", names}, {"models", models}});
      const auto t0 = std::chrono::steady_clock::now();
      int total = 0;
      std::set<std::string> shown;
      std::map<std::string, int> giving;
      for (std::size_t k = 0; k < chosen.size(); ++k) {
        const Lib& l = *chosen[k];
        write("status", {{"library", l.name}, {"message", "analyzing the query"}});
        Slot slot(this);  // analysis and search both hold a compute slot
        const auto q = prepared(*s, l);
        write("status", {{"library", l.name}, {"message", "searching " + std::to_string(l.sugg->size()) + " models"}});
        const SuggestResult r = suggest(*q, *l.sugg, opts[k], [&](const SuggestModelReport& m, const std::vector<Suggestion>& fresh) {
          json list = json::array();
          for (const auto& sg : fresh) {
            list.push_back(suggestion_json(l, sg));
            shown.insert(l.name + "|" + sg.id);
          }
          const ModelRecord& rec = l.record(m.model_index);
          write("model", {{"library", l.name}, {"model_rank", m.model_rank}, {"model_id", rec.id},
                          {"model_name", fs::path(rec.path).filename().string()}, {"class", rec.class_name},
                          {"ms", m.ms}, {"repeats", m.repeats}, {"unclear", m.unclear}, {"suggestions", list}});
        });
        int gave = 0;
        for (const auto& m : r.models) gave += m.suggestions > 0;
        giving[l.name] = gave;
        total += static_cast<int>(r.suggestions.size());
        json ranked = json::array();
        for (const auto& sg : r.suggestions) ranked.push_back(sg.id);
        write("library-done", {{"library", l.name}, {"count", r.suggestions.size()}, {"ranked", ranked},
                               {"models_examined", r.models.size()}, {"seconds", r.seconds}, {"reason", r.reason}});
      }
      {
        std::lock_guard lock(s->mutex);
        if (s->batch == batch) {
          s->shown = shown;
          for (const auto& [n, g] : giving) s->giving[n] = g;
        }
      }
      write("done", {{"batch", batch}, {"count", total},
                     {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()}});
    } catch (const StreamClosed&) {
      return false;
    } catch (const std::exception& e) {
      try {
        const HttpError* he = dynamic_cast<const HttpError*>(&e);
        write("error", {{"error", e.what()}, {"status", he ? he->status : 500}});
      } catch (...) {
        return false;
      }
    }
    sink.done();
    return true;
  });
}

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.o = std::move(options);
  m.guard = std::make_unique<AccessGuard>(m.o.token);  // checks a given token first
  if (m.o.libraries.empty()) throw InputError("serve: give at least one --library");
  for (const auto& p : m.o.libraries) {
    auto l = std::make_unique<Lib>();
    l->path = p;
    LibraryStore store = LibraryStore::open(p, OpenMode::kReadOnly);
    l->sugg = std::make_unique<SuggestionLibrary>(SuggestionLibrary::load(store));
    for (const DamagedModel& d : l->sugg->damaged()) std::fprintf(stderr, "serve: warning: %s\n", printable(d.message).c_str());
    if (l->sugg->size() == 0)
      throw InputError(p.string() + ": no model has segments and local signatures yet; run `inspire index` on it again");
    if (auto n = store.meta_get("samples")) l->analyze.sampling.count = std::stoi(*n);
    std::string name = p.stem().string();
    std::erase_if(name, [](char c) { return c == '/' || c == ',' || c == '|' || c == '%' || c == '?' || c == '#'; });
    if (name.empty()) name = "library";
    std::string unique = name;
    for (int k = 2; std::any_of(m.libs.begin(), m.libs.end(), [&](const auto& x) { return x->name == unique; }); ++k)
      unique = name + "-" + std::to_string(k);
    l->name = unique;
    for (int i = 0; i < l->sugg->size(); ++i) l->by_id[l->record(i).id] = i;
    m.libs.push_back(std::move(l));
  }
  m.web_root = m.o.web_root;
  if (m.web_root.empty()) {
    std::error_code ec;
    m.web_root = fs::read_symlink("/proc/self/exe", ec).parent_path() / "web";
  }
  if (!fs::exists(m.web_root / "index.html"))
    throw InputError("serve: the web UI is not built (" + (m.web_root / "index.html").string() + " is missing); run `make web`");
  if (!m.o.watch_folder.empty()) {
    WatchFolderOptions wo;
    wo.folder = m.o.watch_folder;
    wo.interval_s = m.o.watch_interval_s;
    m.watch = std::make_unique<WatchFolder>(wo);
  }
  m.free_slots = m.o.max_compute > 0 ? m.o.max_compute : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  m.tmp_dir = fs::temp_directory_path() / ("inspire-serve-" + std::to_string(::getpid()) + "-" + random_id().substr(0, 8));
  fs::create_directories(m.tmp_dir);
  fs::permissions(m.tmp_dir, fs::perms::owner_all, fs::perm_options::replace);  // uploads: the user's alone
  HttpLimits hl;
  hl.max_connections = std::max(8, m.o.max_connections);
  hl.head_timeout_s = m.o.head_timeout_s;
  hl.max_body_bytes = m.o.max_upload_bytes;
  m.http = std::make_unique<BoundedHttpServer>(hl);
  m.guard_and_errors();
  m.routes();
}

Server::~Server() {
  stop();
  std::error_code ec;
  fs::remove_all(impl_->tmp_dir, ec);
}

int Server::start() {
  Impl& m = *impl_;
  if (m.started) return m.bound_port;
  m.bound_port = m.http->bind(m.o.host, m.o.port);
  if (m.bound_port <= 0)
    throw InputError("serve: cannot listen on " + m.o.host + ":" + std::to_string(m.o.port) + " (in use? try --port 0)");
  m.guard->listen_on(m.o.host, m.bound_port);
  m.started = true;
  m.thread = std::thread([&m] {
    m.http->listen_after_bind();
    std::lock_guard lock(m.done_mu);
    m.done = true;
    m.done_cv.notify_all();
  });
  if (m.o.warm_up_mb > 0) {
    for (auto& l : m.libs) l->warming = true;
    m.warm_thread = std::thread([&m] {
      const std::size_t budget = m.o.warm_up_mb << 20;
      std::size_t before = 0;  // bytes the libraries warmed earlier hold
      for (auto& l : m.libs) {
        std::size_t now = 0;
        if (before < budget)
          l->sugg->warm_up([&](int done, int, std::size_t bytes) {
            l->warmed = done;
            now = bytes;
            return before + bytes < budget && !m.stopping.load();
          });
        before += now;
        l->warming = false;
      }
    });
  }
  return m.bound_port;
}

void Server::stop() {
  Impl& m = *impl_;
  if (!m.started) return;
  m.stopping = true;
  if (m.watch) m.watch->stop();
  m.http->shutdown();
  if (m.thread.joinable()) m.thread.join();
  if (m.warm_thread.joinable()) m.warm_thread.join();  // stops after the model it is on
  m.started = false;
}

void Server::wait() {
  Impl& m = *impl_;
  std::unique_lock lock(m.done_mu);
  m.done_cv.wait(lock, [&] { return m.done; });
}

int Server::port() const { return impl_->bound_port; }

const std::string& Server::token() const { return impl_->guard->token(); }

std::string Server::open_url() const { return impl_->guard->open_url(); }

std::string Server::url() const {
  const std::string host = impl_->o.host == "0.0.0.0" ? "127.0.0.1" : impl_->o.host;
  return "http://" + host + ":" + std::to_string(impl_->bound_port) + "/";
}

}  // namespace inspire
