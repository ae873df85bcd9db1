// The suggestion library an evaluation runs against: the meshes of its folders analyzed in
// memory (segmentation and local signatures included), or read from a library indexed from
// them (`inspire index`), with each library model's file. Shared by the part-completion
// evaluations (eval/suggestion_eval.h, eval/completion_eval.h).
#pragma once

#include <filesystem>
#include <memory>
#include <vector>

#include "core/progress.h"
#include "library/analyze.h"
#include "suggest/suggestion_library.h"

namespace inspire {

struct EvalLibraryOptions {
  AnalyzeOptions analyze;  // per-model pipeline (library_stages is forced on)
  // An indexed library to read instead of analyzing (empty: analyze). Each of its models must
  // be one of the given files; files it lacks (failed or never indexed) are left out.
  std::filesystem::path library;
};

struct EvalLibrary {
  std::unique_ptr<SuggestionLibrary> library;
  std::vector<std::filesystem::path> files;  // per library model i: its file (canonical)
  std::vector<int> file_model;  // per given file: its library model, -1 when it is not in the library
  double seconds_per_model = 0;  // analysis wall time per model (0 for a stored library)
  int samples = 0;               // samples per model of a stored library (0: the analysis's)
};

// The library of `files` (mesh paths; a model's class is its parent folder's name). Files that
// cannot be analyzed are left out (file_model -1). Throws InputError when a stored library
// cannot be opened or holds a model that is not one of `files`. Analysis runs on the calling
// arena's threads (one model per thread).
EvalLibrary build_eval_library(const std::vector<std::filesystem::path>& files, const EvalLibraryOptions& options,
                               const ProgressFn& progress = {});

}  // namespace inspire
