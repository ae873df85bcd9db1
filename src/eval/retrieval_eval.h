// `inspire eval retrieval`: retrieval quality of D3 (and the D2 baseline) on a labeled
// folder of models, as BRIEF.md "How we measure quality" defines it.
#pragma once

#include <filesystem>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/progress.h"
#include "eval/retrieval_metrics.h"
#include "library/analyze.h"

namespace inspire {

struct RetrievalEvalOptions {
  AnalyzeOptions analyze;  // per-model pipeline (same as indexing)
  int max_queries = 0;     // > 0: score only this many queries (every k-th, reproducible)
  int threads = 0;         // analysis threads (0 = all cores)
  bool rerank = true;      // D3 figures from the neighbourhood re-ranking (LibraryIndex
                           // search order); the raw D3 ranking is reported beside them
};

struct RetrievalEvalResult {
  RetrievalScores d3;             // nn ft st dcg of the D3 signature
  RetrievalScores d2;             // the same for the D2 baseline, same run (raw ranking)
  RetrievalScores d3_raw;         // D3 ranked by raw similarity (paper), same run
  bool reranked = false;          // d3 holds the re-ranked figures
  double graph_build_ms = 0;      // building the library's neighbourhood graph (all cores)
  int library_models = 0;         // models in the library folder
  int failed = 0;                 // files that could not be analyzed
  double compare_us = 0;          // one D3 compare, single core
  double scan_ms = 0;             // one query against the whole library (D3 scan plus
                                  // re-ranking), single core
  double index_s_per_model = 0;   // load + retrieval analysis CPU time per model, one thread
  nlohmann::json per_class;       // {"Class": {"nn":..,"ft":..,...}} for D3
  std::vector<double> pr_d3;      // mean 11-point interpolated precision at recall 0, 0.1, .., 1
  std::vector<double> pr_d2;      //   (retrieval_metrics.h) of D3 as searched, and of D2
  // Up to kExamples queries whose first result is of their class ("hit") and as many whose
  // first result is not ("miss"), in query order: {"query": path, "class", "hit": bool,
  // "top": [{"path", "class"}, ...5]} for the D3 ranking as searched.
  nlohmann::json examples = nlohmann::json::array();
  static constexpr int kExamples = 3;
};

// Class of each model = its parent folder's name. `library_dir` holds one folder per class
// with mesh files of any supported format. Without `query_dir`, every library model is a
// leave-one-out query (C-1 relevant); with it, each query model ranks the whole library
// (C relevant, C = its class's size in the library). Throws InputError for a missing folder
// or a folder without meshes.
RetrievalEvalResult evaluate_retrieval(const std::filesystem::path& library_dir,
                                       const std::optional<std::filesystem::path>& query_dir,
                                       const RetrievalEvalOptions& options, const ProgressFn& progress = {});

nlohmann::json to_json(const RetrievalEvalResult& r);

}  // namespace inspire
