// `inspire eval completion`: label-free part completion, end to end (BRIEF.md "Label-free
// completion (fill)"; issue 30). For each test a part is cut from a model of the folder (a
// labeled part where the model has <stem>_labels.txt, otherwise a shell group: one connected
// shell, or a shell with its mirror images across the model's bounding-box mid-planes), the cut
// model asks for suggestions with itself left out of the library, and each of the first 12
// suggestions is placed automatically as the UI's Add does (assembly/place; when it is not
// confident, the part carried from its model's unit cube into the query's). A placed suggestion
// fills the hole when it covers at least half of the cut part's surface samples within 5% of
// the model's diagonal and at least half of its own samples lie within that distance of the cut
// part. This measures retrieval, segmentation, correspondence and placement together, on any
// folder. Figures also for each half of the tests (model id parity, eval/model_id.h).
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

#include "assembly/place.h"
#include "core/progress.h"
#include "library/analyze.h"
#include "suggest/suggest.h"

namespace inspire {

struct CompletionEvalOptions {
  AnalyzeOptions analyze;   // per-model pipeline (library_stages is forced on for the library)
  SuggestOptions suggest;   // suggestion settings under test
  PlacementOptions placement;  // automatic placement of each suggestion
  // Folders of further library models: in the library, never cut (they give suggestions only).
  std::vector<std::filesystem::path> distractors;
  // An indexed library of the folder and the distractors (`inspire index DIR DISTRACTORS...`) to
  // use instead of analyzing them (empty: analyze). Its models must be meshes of those folders.
  std::filesystem::path library;
  int max_queries = 0;      // > 0: run only this many tests (the first of the seeded model order)
  std::uint64_t seed = 2010;  // order in which the folder's models give their tests
  int threads = 0;          // analysis and placement threads (0 = all cores)
  float min_part_share = 0.02f;  // parts covering less of the model's area are not tested
  float max_labeled_share = 0.50f;  // ... nor labeled parts covering more (as eval suggestion)
  float max_shell_share = 0.30f;    // ... nor shell groups covering more
  int max_parts_per_model = 2;  // parts tested per model (a seeded choice among its eligible ones)
  float mirror_tolerance = 0.02f;  // a shell's mirror image: centroid within this share of the
                                   // diagonal of the reflected one, area within 10%
  int placed = 12;          // suggestions placed per test (fill_at_12 needs 12)
  float fill_distance = 0.05f;  // share of the model's bounding-box diagonal
  float fill_share = 0.5f;  // both coverages needed for a fill
  int fill_samples = 400;   // surface samples of the cut part and of each placed part
  bool keep_model = false;  // leave the cut model in the library (can it give its own part back?)
  bool per_test = false;    // also report every test (CompletionEvalResult::tests)
};

struct CompletionEvalResult {
  double fill_at_4 = 0;        // share of tests with a fill among the first 4 suggestions
  double fill_at_12 = 0;       // ... among the first 12
  double confident_share = 0;  // share of placements assembly/place was confident about
  double same_class_share = 0; // share of the first 12 suggestions from a model of the cut model's folder
  double seconds_per_test = 0; // median wall time of one test: suggestions and placements
  double mean_suggestions = 0; // suggestions per test
  int count = 0;               // tests run
  int labeled_tests = 0;       // of which cut a labeled part (the rest a shell group)
  int library_models = 0;
  int models_without_tests = 0;  // models of the folder with no part to cut (one shell, no labels)
  double index_s_per_model = 0;  // library analysis (0 for a stored library)
  nlohmann::json halves;       // {"rule", "even": {count, fill_at_4, fill_at_12}, "odd": ...}
  nlohmann::json tests;        // with per_test: [{"model", "part", "share", "fill_rank", "page": [...]}]
};

// Throws InputError for a missing folder, one without meshes, or a stored library that does
// not match the folders.
CompletionEvalResult evaluate_completion(const std::filesystem::path& dir, const CompletionEvalOptions& options,
                                         const ProgressFn& progress = {});

nlohmann::json to_json(const CompletionEvalResult& r);

// How well `placed` fills the hole left by `cut` (both in the same coordinates): the share of
// `cut`'s surface samples within `distance` of `placed`, and of `placed`'s within `distance` of
// `cut` (samples: count per mesh, seeded). Zero for an empty mesh.
struct FillCoverage {
  float of_cut = 0;
  float of_placed = 0;
};
FillCoverage fill_coverage(const Mesh& cut, const Mesh& placed, float distance, int samples);

// The shell groups of `mesh`: its connected shells (welded vertices), each with its mirror
// images across the three mid-planes of the bounding box (centroid within tolerance times the
// diagonal of the reflection, area within 10%), every shell in one group only, in face order of
// their first shells. Faces of each group, sorted.
std::vector<std::vector<int>> shell_groups(const Mesh& mesh, float tolerance);

}  // namespace inspire
