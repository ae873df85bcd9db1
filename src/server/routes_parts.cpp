// The parts placed on a session's query: add (placed automatically), move / glue / mirror /
// remesh, delete, and a part's mesh.
#include "server/server_state.h"

#include <algorithm>

#include "assembly/similarity.h"
#include "core/error.h"
#include "geometry/normalize.h"
#include "io/export_mesh.h"
#include "server/mesh_codec.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace inspire {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

// Where part `pid` is in s.parts; HttpError 404 when the session has no such part. Caller holds s.mutex.
std::size_t part_index(const Session& s, int pid) {
  const auto it = std::find_if(s.parts.begin(), s.parts.end(), [&](const SessionPart& p) { return p.id == pid; });
  if (it == s.parts.end()) throw HttpError(404, "this session has no part " + std::to_string(pid));
  return static_cast<std::size_t>(it - s.parts.begin());
}

}  // namespace

void ServerState::add_part(const httplib::Request& req, httplib::Response& res) {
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
}

void ServerState::patch_part(const httplib::Request& req, httplib::Response& res) {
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
  const std::size_t at = part_index(*s, pid);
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
}

void ServerState::delete_part(const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  const int pid = std::stoi(req.matches[2]);
  std::lock_guard lock(s->mutex);
  const std::size_t at = part_index(*s, pid);
  s->checkpoint();
  s->parts.erase(s->parts.begin() + static_cast<std::ptrdiff_t>(at));
  reply_json(res, 200, state_json(*s));
}

// The part's mesh in its local frame (apply the part's transform to place it), glue and
// mirror applied.
void ServerState::part_mesh(const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  const int pid = std::stoi(req.matches[2]);
  SessionPart p;
  std::shared_ptr<const Mesh> query;
  std::vector<SessionPart> others;
  {
    std::lock_guard lock(s->mutex);
    p = s->parts[part_index(*s, pid)];
    query = s->query;
  }
  const PartFinishResult w = part_world(p, *query);
  const Eigen::Matrix4f inv = p.transform.inverse();
  res.set_header("X-Part-Version", std::to_string(p.version));
  std::string notes;
  for (const auto& n : w.notes) notes += (notes.empty() ? "" : "; ") + n;
  if (!notes.empty()) res.set_header("X-Part-Notes", notes);
  res.set_content(encode_mesh(transformed_mesh(w.mesh, inv)), "application/octet-stream");
}

void ServerState::register_parts_routes(httplib::Server& h) {
  h.Post(R"(/api/sessions/([0-9a-f]{32})/parts)",
         [this](const httplib::Request& req, httplib::Response& res) { add_part(req, res); });
  h.Patch(R"(/api/sessions/([0-9a-f]{32})/parts/([0-9]{1,9}))",
          [this](const httplib::Request& req, httplib::Response& res) { patch_part(req, res); });
  h.Delete(R"(/api/sessions/([0-9a-f]{32})/parts/([0-9]{1,9}))",
           [this](const httplib::Request& req, httplib::Response& res) { delete_part(req, res); });
  h.Get(R"(/api/sessions/([0-9a-f]{32})/parts/([0-9]{1,9})/mesh)",
        [this](const httplib::Request& req, httplib::Response& res) { part_mesh(req, res); });
}

}  // namespace inspire
