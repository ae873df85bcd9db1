// `inspire library merge`: one library from several (the shard libraries of `inspire index
// --shard K/N`, or any libraries indexed with the same analysis settings).
//
// Every model is copied with its record (indexed_at kept) and all its blobs byte for byte,
// every recorded failure with its time, the meta settings too; model ids are new, given in
// path order. Then what is built over all models (the re-ranking neighbourhood graph,
// library/stored_graph.h) is built over the merged set. The output is written to a temporary
// file beside it and renamed over it at the end, so it is either the old file or the whole
// merge, never half.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/progress.h"
#include "library/stored_graph.h"

namespace inspire {

struct MergeOptions {
  bool replace = false;  // replace an existing output file that is not one of the inputs
};

// A path held by more than one input.
struct MergeConflict {
  std::string path;          // the model's source file
  std::string kept_from;     // the library whose copy was kept (the newer indexed_at; on a tie the earlier input)
  std::string dropped_from;  // a library whose copy was dropped
  std::int64_t kept_indexed_at = 0;     // unix seconds
  std::int64_t dropped_indexed_at = 0;  // unix seconds
  bool same_content = false;            // both copies had the same content hash
};

struct MergeResult {
  int inputs = 0;      // libraries read
  int models = 0;      // models written
  int failures = 0;    // failure records written (a file refused by a run, newer than any model of its path)
  std::vector<MergeConflict> conflicts;  // paths in several inputs, one entry per dropped copy
  std::vector<std::string> notes;        // other things worth a line (meta settings that differed)
  GraphUpdateResult graph;               // the re-ranking graph built over the merged models
  double seconds = 0;                    // wall time
};

// Merges the libraries `inputs` (at least one; each an existing Inspire library, none given
// twice) into `output`. Refuses, with an InputError whose one line names the files, inputs
// made with different analysis settings (meta "analysis"; an input without models may have
// none), an input given twice, an output that exists and is not an input unless
// options.replace, an existing output that is not an Inspire library (never replaced), and an
// output directory that does not exist. A path in several inputs keeps
// the copy with the newer indexed_at (listed in conflicts). A failure record is kept when it
// is newer than every copy of its path. `progress` (optional) sees (models written, total).
// The output is complete and in place when this returns; on an error it is untouched.
MergeResult merge_libraries(const std::vector<std::filesystem::path>& inputs, const std::filesystem::path& output,
                            const MergeOptions& options = {}, const ProgressFn& progress = {});

}  // namespace inspire
