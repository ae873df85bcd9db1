// The settings each `inspire eval` run can change without a code edit (--set key=value):
// every numeric and boolean field of the options the evaluation runs with, by dotted name.
// `inspire eval <kind> --library-data DIR --set help` lists them with their defaults.
#pragma once

#include <string>

#include "core/tunables.h"
#include "eval/correspondence_eval.h"
#include "library/analyze.h"
#include "search/neighbourhood_rerank.h"
#include "suggest/suggest.h"

namespace inspire {

// The per-model pipeline under `prefix` ("analyze."): sampling, sdf, d3, d2, segmentation (with
// its graph, cut, merge, symmetry and transfer), local signatures. Binds pointers into `options`.
void add_tunables(Tunables& registry, AnalyzeOptions& options, const std::string& prefix);

// The segmentation alone under `prefix` (as under "analyze.segmentation."); for benchmarks.
void add_tunables(Tunables& registry, SegmentationOptions& options, const std::string& prefix);

// The neighbourhood re-ranking of retrieval under `prefix` ("rerank.").
void add_tunables(Tunables& registry, RerankOptions& options, const std::string& prefix);

// What `inspire eval correspondence` runs with: sampling., sdf., signature., index. keys.
void add_tunables(Tunables& registry, CorrespondenceEvalOptions& options);

}  // namespace inspire
