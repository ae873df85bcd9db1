// `inspire eval retrieval`: retrieval quality of the library's ranking (the fused similarity of
// search/global_index.h, re-ranked) on a labeled folder of models, as BRIEF.md "How we measure
// quality" defines it, beside each descriptor alone in the same run (D3, D2, the panorama) and
// both fixed halves of the queries (model id parity, eval/model_id.h).
#pragma once

#include <filesystem>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/progress.h"
#include "eval/retrieval_metrics.h"
#include "library/analyze.h"
#include "search/neighbourhood_rerank.h"

namespace inspire {

struct RetrievalEvalOptions {
  AnalyzeOptions analyze;  // per-model pipeline (same as indexing)
  int max_queries = 0;     // > 0: score only this many queries (every k-th, reproducible)
  int threads = 0;         // analysis threads (0 = all cores)
  bool rerank = true;      // searched figures from the neighbourhood re-ranking (LibraryIndex
                           // search order); the raw rankings are reported beside them
  RerankOptions rerank_options;  // the re-ranking's settings (both graphs of the run)
};

// Figures of one ranking: all queries, and each half of them (even and odd model ids).
struct RetrievalFigures {
  RetrievalScores all, even, odd;
};

struct RetrievalEvalResult {
  RetrievalFigures searched;      // the library's ranking: fused similarity, re-ranked (rerank)
  RetrievalFigures fused_raw;     // the fused similarity, raw
  RetrievalFigures d3;            // D3 alone, re-ranked by its own graph (rerank; the ranking
                                  // before the panorama)
  RetrievalFigures d3_raw;        // D3 ranked by raw similarity (paper)
  RetrievalFigures d2;            // the D2 baseline (raw)
  RetrievalFigures panorama;      // the panorama alone (raw)
  bool reranked = false;          // searched holds the re-ranked figures
  double graph_build_ms = 0;      // building the library's neighbourhood graph (all cores)
  int library_models = 0;         // models in the library folder
  int failed = 0;                 // files that could not be analyzed
  double compare_us = 0;          // one D3 compare, single core
  double panorama_compare_us = 0; // one panorama compare (L1 of the features), single core
  double scan_ms = 0;             // one query against the whole library (fused scan plus
                                  // re-ranking), single core
  double index_s_per_model = 0;   // load + retrieval analysis CPU time per model, one thread
  // Mean stored bytes per model of each descriptor ({"d3", "d2", "panorama"}: blob sizes) and
  // the bytes per model the scan indices hold in memory.
  nlohmann::json bytes_per_model, memory_per_model;
  nlohmann::json per_class;       // {"Class": {"nn":..,"ft":..,...}} as searched
  std::vector<double> pr_d3;      // mean 11-point interpolated precision at recall 0, 0.1, .., 1
  std::vector<double> pr_d2;      //   (retrieval_metrics.h) as searched, and of D2
  // Up to kExamples queries whose first result is of their class ("hit") and as many whose
  // first result is not ("miss"), in query order: {"query": path, "class", "hit": bool,
  // "top": [{"path", "class"}, ...5]} for the ranking as searched.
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
