// A suggestion id ("<model id>.<segment>", suggest/suggest.h) resolved against a library file:
// the source model's mesh in its original units and the faces of the segment. What `inspire
// assemble` and the server hand to place_suggestion / assemble.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/mesh.h"
#include "library/store.h"

namespace inspire {

struct SuggestionPart {
  std::string id;             // as given
  std::int64_t model_id = 0;
  int segment = 0;
  ModelRecord record;         // the library model
  Mesh model;                 // its mesh, original units (load_mesh of record.path)
  std::vector<int> faces;     // faces of `model` in the segment
};

// Splits "<model id>.<segment>"; throws InputError naming the id when malformed.
std::pair<std::int64_t, int> split_suggestion_id(const std::string& id);

// Resolves `id` in `store` and loads the model's mesh. Throws InputError naming the id for a
// malformed id, a model this library does not have, a model indexed without segments, a
// segment it does not have, or a source file that is missing or changed since indexing.
SuggestionPart load_suggestion_part(const LibraryStore& store, const std::string& id);

}  // namespace inspire
