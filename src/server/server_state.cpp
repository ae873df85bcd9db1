#include "server/server_state.h"

#include "assembly/similarity.h"
#include "core/error.h"
#include "geometry/normalize.h"
#include "io/load_mesh.h"
#include "server/access_guard.h"

namespace inspire {
namespace fs = std::filesystem;
using json = nlohmann::json;

std::shared_ptr<const Mesh> Lib::source(int i) const {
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

ServerState::Slot::Slot(ServerState* s) : state(s) {
  std::unique_lock lock(state->slot_mu);
  state->slot_cv.wait(lock, [&] { return state->free_slots > 0; });
  --state->free_slots;
}

ServerState::Slot::~Slot() {
  {
    std::lock_guard lock(state->slot_mu);
    ++state->free_slots;
  }
  state->slot_cv.notify_one();
}

const Lib& ServerState::lib(const std::string& name) const {
  for (const auto& l : libs)
    if (l->name == name) return *l;
  throw HttpError(404, "unknown library '" + name + "'");
}

std::shared_ptr<Session> ServerState::session(const std::string& id) {
  std::lock_guard lock(sessions_mu);
  auto it = sessions.find(id);
  if (it == sessions.end()) throw HttpError(404, "unknown session '" + id + "' (it may have expired; reload the page)");
  return it->second;
}

std::shared_ptr<Session> ServerState::new_session() {
  auto s = std::make_shared<Session>(AccessGuard::random_token());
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

PartFinishResult ServerState::part_world(const SessionPart& p, const Mesh& query) {
  PartFinishOptions fo;
  fo.glue = p.glue, fo.mirror = p.mirror, fo.remesh = p.remesh;
  return finish_part(transformed_mesh(*p.local, p.transform), query, fo);
}

nlohmann::json ServerState::part_json(const SessionPart& p) {
  return json{{"id", p.id},         {"library", p.library}, {"suggestion", p.suggestion}, {"label", p.label},
              {"transform", transform_json(p.transform)}, {"glue", p.glue}, {"mirror", p.mirror},
              {"remesh", p.remesh}, {"version", p.version}, {"placement", p.placement},
              {"faces", p.local->num_faces()}};
}

nlohmann::json ServerState::state_json(const Session& s) const {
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

void ServerState::set_query(Session& s, Mesh m, const std::string& name, const std::string& source, bool keep_parts) {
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

Mesh ServerState::composite(const Mesh& query, const std::vector<SessionPart>& parts) {
  std::vector<Mesh> worlds;
  worlds.reserve(parts.size());
  for (const auto& p : parts) worlds.push_back(part_world(p, query).mesh);
  std::vector<const Mesh*> all{&query};
  std::vector<std::string> names{"query"};
  for (std::size_t k = 0; k < worlds.size(); ++k) all.push_back(&worlds[k]), names.push_back("part" + std::to_string(parts[k].id));
  return concat_meshes(all, names);
}

std::shared_ptr<const SuggestQuery> ServerState::prepared(Session& s, const Lib& lib) {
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

SuggestOptions ServerState::suggest_options(const Session& s, const Lib& lib, int models) const {
  SuggestOptions so;
  so.models = models;
  so.lambda = s.lambda;
  if (auto it = s.more_like.find(lib.name); it != s.more_like.end()) so.more_like = it->second;
  if (auto it = s.fewer_like.find(lib.name); it != s.fewer_like.end()) so.fewer_like = it->second;
  if (s.exclude_library == lib.name) so.exclude_model = s.exclude_model;
  return so;
}

}  // namespace inspire
