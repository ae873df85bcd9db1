// Card pictures for clients that draw no 3D of their own (the Blender add-on's suggestion
// list): a suggestion's segment in red on its faint source model, one 3/4 view, as PNG.
//
//   GET /api/libraries/{lib}/suggestions/{id}/preview.png[?size=N]   N pixels square, 64..512
//                                                                    (default 160)
//
// The source model is read from its file (io/load_mesh) and drawn with its file's up axis
// (LoadMeshResult::up_axis; +Y when the file does not say). Answers are cached in memory
// (bounded) and sent with Cache-Control max-age. Errors are JSON {"error", "status"}: 404 for
// an unknown library or suggestion id, 400 for a bad size, 410 when the model's file can no
// longer be read or changed since indexing, 503 when off-screen rendering is not available.
// The route sits behind the server's access guard like every /api route.
#pragma once

#include <functional>
#include <string>

namespace httplib {
class Server;
}

namespace inspire {

class SuggestionLibrary;

// The library the server serves under `name`, or null.
using FindSuggestionLibrary = std::function<const SuggestionLibrary*(const std::string& name)>;

// Adds the route to `http`. `find` is called from request threads (it must be thread-safe, as
// a lookup in the server's immutable library list is). Rendering goes through one off-screen
// renderer behind a mutex: one picture at a time, a few tens of milliseconds each.
void register_card_preview_route(httplib::Server& http, FindSuggestionLibrary find);

}  // namespace inspire
