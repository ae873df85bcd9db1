#include "assembly/suggestion_part.h"

#include <cerrno>
#include <cstdlib>

#include "core/error.h"
#include "io/load_mesh.h"
#include "library/model_blobs.h"
#include "library/segment_labels.h"

namespace inspire {

std::pair<std::int64_t, int> split_suggestion_id(const std::string& id) {
  const auto dot = id.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 >= id.size())
    throw InputError("suggestion id '" + id + "' is malformed (expected <model id>.<segment>, e.g. 12.3)");
  for (std::size_t i = 0; i < id.size(); ++i)
    if (i != dot && (id[i] < '0' || id[i] > '9'))
      throw InputError("suggestion id '" + id + "' is malformed (expected <model id>.<segment>, e.g. 12.3)");
  errno = 0;
  const long long model = std::strtoll(id.substr(0, dot).c_str(), nullptr, 10);
  const long seg = std::strtol(id.substr(dot + 1).c_str(), nullptr, 10);
  if (errno != 0 || seg > 1'000'000) throw InputError("suggestion id '" + id + "' is malformed (number out of range)");
  return {model, static_cast<int>(seg)};
}

SuggestionPart load_suggestion_part(const LibraryStore& store, const std::string& id) {
  SuggestionPart p;
  p.id = id;
  std::tie(p.model_id, p.segment) = split_suggestion_id(id);
  const auto rec = store.find_by_id(p.model_id);
  if (!rec)
    throw InputError("suggestion id '" + id + "' does not exist in library " + store.path().string() + " (no model " +
                     std::to_string(p.model_id) + ")");
  p.record = *rec;
  const auto blob = store.get_blob(p.model_id, kBlobSegments);
  if (!blob)
    throw InputError("suggestion id '" + id + "': model " + std::to_string(p.model_id) +
                     " was indexed without segments; run `inspire index` again");
  const SegmentLabels labels = segment_labels_from_bytes(*blob);
  for (std::size_t f = 0; f < labels.face_segment.size(); ++f)
    if (labels.face_segment[f] == p.segment) p.faces.push_back(static_cast<int>(f));
  if (p.faces.empty())
    throw InputError("suggestion id '" + id + "': model " + std::to_string(p.model_id) + " has no segment " +
                     std::to_string(p.segment));
  try {
    p.model = load_mesh(rec->path).mesh;
  } catch (const InputError& e) {
    throw InputError("suggestion id '" + id + "': cannot load its model: " + e.what());
  }
  if (p.model.num_faces() != rec->faces || static_cast<std::size_t>(p.model.num_faces()) != labels.face_segment.size())
    throw InputError("suggestion id '" + id + "': " + rec->path + " changed since it was indexed; run `inspire index` again");
  return p;
}

}  // namespace inspire
