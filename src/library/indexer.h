// `inspire index`: builds or updates a library file from folders and files of meshes.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/progress.h"
#include "library/analyze.h"
#include "library/shard.h"
#include "library/stored_graph.h"

namespace inspire {

struct IndexOptions {
  IndexOptions() { analyze.library_stages = true; }
  AnalyzeOptions analyze;   // per-model pipeline settings (samples, SDF, signatures, segments)
  int threads = 0;          // worker threads (0 = all cores)
  bool force = false;       // re-analyze files even when their hash is unchanged
  bool retry_failed = false;  // try files that failed before even when they are unchanged
  ShardSpec shard;          // index only the files of this shard (library/shard.h); default: all
  bool store_graph = true;  // bring the stored re-ranking graph up to date at the end of the run
};

struct IndexFileError {
  std::string path;     // the file that could not be used
  std::string message;  // why, one line
  bool earlier = false; // refused by an earlier run and unchanged since: not tried again
};

struct IndexResult {
  int added = 0;        // files new to the library
  int updated = 0;      // files whose content changed (or forced)
  int unchanged = 0;    // skipped: same path and content hash
  int upgraded = 0;     // unchanged files that only needed new stages (e.g. segments, or the
                        // local signature recipe in place of stored local signatures)
  std::int64_t bytes_reclaimed = 0;  // the library file shrank by this much (free pages given back)
  int panoramas_added = 0;  // models of an older library (or of other panorama options) whose
                            // panorama was made from their file and stored samples alone
  int repaired = 0;     // unchanged files whose stored data was damaged, made again
  int failed = 0;       // files that could not be used now (see errors)
  int refused_before = 0;  // unchanged files that failed before, passed over (in errors, `earlier`)
  std::vector<IndexFileError> errors;
  double seconds = 0;   // wall time
  double cpu_seconds_per_model = 0;  // mean CPU time of one model's analysis (one thread, after loading)
  int other_shards = 0;  // files of the inputs left to the other shards (with options.shard)
  GraphUpdateResult graph;   // what became of the stored re-ranking graph (with options.store_graph)
  std::string graph_error;   // non-empty: why the graph could not be stored (one line; the models are)
};

// Expands `inputs` (files, or folders searched recursively for mesh files) into a sorted
// list of absolute, normalized mesh paths. A missing input throws InputError naming it.
std::vector<std::filesystem::path> collect_mesh_files(const std::vector<std::filesystem::path>& inputs);

// Indexes every mesh of `inputs` into the library at `library` (created when missing).
// Parallel over files (TBB); each model is written in its own transaction as soon as it is
// analyzed, so a killed run resumes where it stopped. A file that cannot be used is
// reported in the result, recorded in the library with its content hash (and passed over by
// later runs until it changes, unless retry_failed), and the run goes on. A model whose stored
// blobs fail their check is made again. Files are parsed in a worker process (io/load_mesh.h),
// so a file that crashes or hangs the parser is one failed file. `on_error` (optional) is
// called for each failure as it happens. The library's class of a model is its parent folder's name.
// With options.shard, only the files of that shard are looked at (the others are counted in
// other_shards and left alone, also when the library holds them). With options.store_graph,
// the library's stored re-ranking graph is then brought up to date (library/stored_graph.h;
// after the progress reaches its total).
// Throws InputError when the library cannot be opened or written, or no input exists.
IndexResult index_library(const std::vector<std::filesystem::path>& inputs, const std::filesystem::path& library,
                          const IndexOptions& options, const ProgressFn& progress = {},
                          const std::function<void(const IndexFileError&)>& on_error = {});

}  // namespace inspire
