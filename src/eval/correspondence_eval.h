// `inspire eval correspondence`: the approximate correspondence search (search/correspondence.h)
// measured against exact all-pairs on the same real query/model pairs (BRIEF.md "Approximate
// search"; paper section 4.1 reports 84% nearest-neighbour hits with 6% error at 0.3 s a pair).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>

#include <nlohmann/json.hpp>

#include "core/progress.h"
#include "descriptors/local_signature.h"
#include "descriptors/shape_diameter.h"
#include "sampling/sample_surface.h"
#include "search/correspondence.h"

namespace inspire {

struct CorrespondenceEvalOptions {
  std::optional<std::filesystem::path> query_dir;  // queries from here; else from the library folder
  int max_queries = 16;           // query models (every k-th of the sorted files, reproducible)
  int models_per_query = 4;       // library models matched per query, alternately of the query's
                                  // class and of another class (never the query itself)
  std::uint64_t seed = 1;         // which library models are paired with each query
  SampleSurfaceOptions sampling;  // N samples per shape (paper: 3000)
  ShapeDiameterOptions sdf;       // SDF step (paper: 120-degree cone of 30 rays)
  LocalSignatureOptions signature;   // local signatures (library pipeline defaults)
  CorrespondenceIndexOptions index;  // the approximate search under test (its threads are forced to 1)
  int threads = 0;                // threads for shape preparation and pairs (0 = all cores); every
                                  // timing is the CPU time of the one thread that did the work
};

struct CorrespondenceEvalResult {
  int count = 0;               // query/model pairs measured
  int queries = 0;             // distinct queries
  int shapes = 0;              // distinct shapes prepared
  int failed = 0;              // shapes that could not be loaded or sampled (their pairs are skipped)
  double recall = 0;           // share of library samples whose approximate best match is an exact
                               // best match (equal exact score; ties count), mean over pairs
  double recall_index = 0;     // same, counting only the identical query sample
  double min_recall = 0;       // worst pair
  double mean_rel_error = 0;   // mean over pairs and samples of (exact - approx) / exact score
  double max_rel_error = 0;    // worst sample
  double speedup = 0;          // exact ms / approximate ms (summed over pairs)
  double ms_per_pair = 0;      // approximate match of one pair, one core (index built beforehand)
  double exact_ms_per_pair = 0;  // exact all-pairs of one pair, one core
  double project_ms = 0, scan_ms = 0, rerank_ms = 0;  // breakdown of ms_per_pair
  double candidates_per_sample = 0;  // exact cor evaluations per library sample (approximate search)
  double build_ms = 0;         // index build per query, one core
  double signature_ms = 0;     // local signatures of one shape (N samples), one core
  double decode_ms = 0;        // one library model's signatures made from its stored recipe
                               // (LocalRecipe::make), one core
  double storage_bytes_per_model = 0;  // LocalRecipe::to_bytes size, mean over library models
  double max_storage_bytes = 0;        // largest
  double memory_bytes_per_model = 0;   // in-memory rows (all pyramid levels), mean
  double orientation_agreement = -1;   // with NormalOrientation::kAuto: share of samples whose
                                       // orientation agrees with the SDF step's ray-parity inside
                                       // test (where that test decided); -1 otherwise
  int samples = 0;             // N per shape
};

// Prepares every shape that takes part (load, unit cube, N samples, SDF, local signatures; the
// library side made again from its recipe as the library makes it), then for each
// query/model pair runs correspondence_exact and CorrespondenceIndex::match on the same
// signatures and compares them. `lpsb_dir` holds one folder per class with mesh files (the
// class of a model is its folder's name). Throws InputError for a missing folder, a folder
// without meshes, fewer than two usable shapes, or bad options.
CorrespondenceEvalResult evaluate_correspondence(const std::filesystem::path& lpsb_dir,
                                                 const CorrespondenceEvalOptions& options = {},
                                                 const ProgressFn& progress = {});

nlohmann::json to_json(const CorrespondenceEvalResult& r);

}  // namespace inspire
