// One browser session of `inspire serve`: its query, its mock-up (the parts the artist added,
// each with a transform and glue / mirror / remesh switches), undo and redo, feedback and the
// suggestions it has been shown. Sessions are owned by the Server's registry through
// shared_ptr; every field is guarded by `mutex` (lock it for any access), so a session may be
// used from several request threads at once.
#pragma once

#include <Eigen/Core>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "suggest/suggest.h"

namespace inspire {

// A part of the mock-up. A value type (undo snapshots copy it).
struct SessionPart {
  int id = 0;                    // unique within the session
  std::string library;           // library name (Server libraries)
  std::string suggestion;        // "<model id>.<segment>" in that library
  std::string label;             // "Airplane 12.obj, segment 3" for the UI
  std::shared_ptr<const Mesh> local;  // the part around its centroid (local frame), query units
  Eigen::Matrix4f transform = Eigen::Matrix4f::Identity();  // local frame -> query units
  bool glue = false, mirror = false, remesh = false;
  int version = 1;               // bumps whenever the part changes (client caches by it)
  std::string placement;         // how the initial placement was found
};

struct Session {
  explicit Session(std::string session_id) : id(std::move(session_id)) {}
  const std::string id;          // 32 hex digits
  std::mutex mutex;              // guards every field below

  std::shared_ptr<const Mesh> query;  // the query, its original units (null until one is loaded)
  std::string query_name;        // file name shown in the UI
  std::string query_source;      // "upload", "library" or "watch"
  int query_version = 0;         // bumps per loaded query
  std::string exclude_library;   // when the query is a library model: leave it out of its library
  std::int64_t exclude_model = -1;
  std::string follow;            // watched file that reloads the query when saved ("" = none)

  std::vector<SessionPart> parts;
  int next_part_id = 1;
  std::vector<std::vector<SessionPart>> undo, redo;  // snapshots of `parts`
  int state_version = 0;         // bumps on every change of query or parts

  // Prepared query of the composite (query + parts) for state_version, per sample count.
  int analysis_version = -1;
  std::map<int, std::shared_ptr<const SuggestQuery>> analysis;

  std::map<std::string, std::vector<std::string>> more_like, fewer_like;  // per library name
  std::set<std::string> discarded, shown;  // "<library>|<id>"
  std::map<std::string, int> giving;       // library -> models that gave suggestions last batch
  float lambda = SuggestOptions{}.lambda;  // diversity of the pages (?lambda= of the last page request)
  int batch = 0;
  std::chrono::steady_clock::time_point last_used = std::chrono::steady_clock::now();

  // Before a change of `parts`: remember the current parts for undo, forget redo.
  void checkpoint();
  bool undo_step();
  bool redo_step();
  // After a new query: no parts, no history, no feedback.
  void reset_for_query();
};

}  // namespace inspire
