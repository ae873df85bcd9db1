// `inspire eval suggestion`: part completion on a labeled library (BRIEF.md "How we measure
// quality"): cut every labeled part covering 2%-50% of a model out of it, ask for
// suggestions with the model left out of the library (or from a separate query folder), and
// check whether the missing part comes back. Figures are also given for each half of the tests
// (even and odd model ids), the halves of the tuning protocol (docs/experiments/README.md).
#pragma once

#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/progress.h"
#include "library/analyze.h"
#include "suggest/suggest.h"

namespace inspire {

struct SuggestionEvalOptions {
  AnalyzeOptions analyze;   // per-model pipeline (library_stages is forced on for the library)
  SuggestOptions suggest;   // suggestion settings under test
  int max_queries = 0;      // > 0: run only this many tests, spread evenly (reproducible)
  int threads = 0;          // analysis threads (0 = all cores)
  float min_label_share = 0.02f;  // labels covering less of the model's area are not tested
  float max_label_share = 0.50f;  // ... nor more
  // An indexed library of the same folder (`inspire index DIR`) to use instead of analyzing
  // every model again (empty: analyze). Every labeled mesh of the folder must be in it, and
  // nothing else. Its stored segmentation and signatures are what is measured.
  std::filesystem::path library;
  bool per_test = false;    // also report every test (SuggestionEvalResult::tests)
  // A separate folder of labeled query models (empty: leave-one-out over the library folder):
  // the tests cut its models' parts; the library is the whole library folder, none left out.
  std::filesystem::path query_dir;
  // Folders of unlabeled library models (never queried, never right): hits and novelty are
  // judged on the labeled suggestions, distractor_share counts the others. With `library`,
  // the stored library must hold them too (`inspire index DIR DISTRACTORS...`).
  std::vector<std::filesystem::path> distractors;
};

struct SuggestionEvalResult {
  double hit_at_4 = 0;        // share of tests with a right suggestion among the first 4
  double hit_at_12 = 0;       // ... among the first 12
  double novelty_at_12 = 0;   // share of the first 12 labeled suggestions whose label is not on the cut query
  double purity = 0;          // mean share of a suggestion's area covered by its majority label
  double seconds_per_query = 0;  // median wall time of one suggestion request
  double mean_suggestions = 0;   // suggestions per test
  int count = 0;              // tests run
  int library_models = 0;     // distractors included
  int distractors = 0;        // library models from the distractor folders
  double distractor_share = 0;  // share of the first 12 suggestions from distractors
  double index_s_per_model = 0;  // library analysis incl. segmentation and local signatures
  nlohmann::json per_class;   // {"Class": {"hit_at_4", "hit_at_12", "count"}}
  // Why tests missed, one count per missed test (hit@12): "retrieval" (no model of the query's
  // class gave suggestions or was turned down by SuggestOptions::model_threshold),
  // "segmentation" (those have no segment whose majority label is the cut one), "threshold"
  // (they have one, but it was not offered), "ranking" (it was offered below rank 12).
  nlohmann::json misses;
  nlohmann::json tests;       // with per_test: [{"model", "class", "label", "hit_rank", "miss", ...}]
  nlohmann::json halves;      // {"rule", "even": {count, hit_at_4, hit_at_12, novelty_at_12}, "odd": ...}
};

// Throws InputError for a missing folder or one without labeled meshes.
SuggestionEvalResult evaluate_suggestions(const std::filesystem::path& library_dir, const SuggestionEvalOptions& options,
                                          const ProgressFn& progress = {});

nlohmann::json to_json(const SuggestionEvalResult& r);

}  // namespace inspire
