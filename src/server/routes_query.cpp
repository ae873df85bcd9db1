// A session's query: an uploaded file, a library model or a file of the watched folder, and
// its mesh.
#include "server/server_state.h"

#include <fstream>
#include <set>

#include "core/error.h"
#include "core/printable.h"
#include "io/load_mesh.h"
#include "server/mesh_codec.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace inspire {
namespace fs = std::filesystem;
using json = nlohmann::json;

// Query upload: the file's bytes as the body, its name in ?name= (the extension picks the reader).
void ServerState::post_query(const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  upload_query(*s, req);
  std::lock_guard lock(s->mutex);
  reply_json(res, 200, state_json(*s));
}

void ServerState::query_from_library(const httplib::Request& req, httplib::Response& res) {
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
}

void ServerState::query_from_watch(const httplib::Request& req, httplib::Response& res) {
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
}

void ServerState::query_mesh(const httplib::Request& req, httplib::Response& res) {
  auto s = session(req.matches[1]);
  std::shared_ptr<const Mesh> q;
  {
    std::lock_guard lock(s->mutex);
    q = s->query;
  }
  if (!q) throw HttpError(409, "no query yet");
  res.set_content(encode_mesh(*q), "application/octet-stream");
}

// The uploaded bytes go to a temp file (removed whatever happens) and are read as the file
// alone (no companion files: an upload opens nothing but itself). A file the parser refuses,
// or that crashes it (load_mesh runs it in a worker process), is 422 with its message.
void ServerState::upload_query(Session& s, const httplib::Request& req) {
  const std::string name = req.get_param_value("name");
  if (name.empty()) throw HttpError(400, "missing ?name= (the uploaded file's name, e.g. hull.obj)");
  if (name.size() > 200) throw HttpError(400, "the file name is too long");
  const std::string ext = ascii_lower(fs::path(name).extension().string());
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

void ServerState::register_query_routes(httplib::Server& h) {
  h.Post(R"(/api/sessions/([0-9a-f]{32})/query)",
         [this](const httplib::Request& req, httplib::Response& res) { post_query(req, res); });
  h.Post(R"(/api/sessions/([0-9a-f]{32})/query/library)",
         [this](const httplib::Request& req, httplib::Response& res) { query_from_library(req, res); });
  h.Post(R"(/api/sessions/([0-9a-f]{32})/query/watch)",
         [this](const httplib::Request& req, httplib::Response& res) { query_from_watch(req, res); });
  h.Get(R"(/api/sessions/([0-9a-f]{32})/query/mesh)",
        [this](const httplib::Request& req, httplib::Response& res) { query_mesh(req, res); });
}

}  // namespace inspire
