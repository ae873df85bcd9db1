// The library's re-ranking neighbourhood graph (search/neighbourhood_rerank.h) over the fused
// similarity LibraryIndex ranks by (search/global_index.h), made at index time and stored in
// the library (library_blobs kind "neighbourhood_graph"), so that opening a
// library reads it instead of computing n similarity rows.
//
// The stored graph names the models it was built over (their ids, in id order) and a checksum
// of each one's stored d3 signature, so a reader uses it only when it was built over exactly
// the models and signatures it loaded, with the same options: then it is bit for bit the graph
// NeighbourhoodGraph::build would make. Anything else (an older library, a library changed by
// a run that was killed before its graph was written, damaged models left out, a filter) is
// told apart, and the reader builds the graph as before. The checksums are those of
// LibrarySignatures::d3_checksums (the panorama's mixed in), so adding panoramas to a library
// makes its graph again.
//
// Blob format (little-endian): magic "INGR", u32 version (1), u32 model count n, u32 kept,
// options (u8 enabled, i32 neighbours, f32 weight_scale, f32 raw_weight), f32 median distance;
// n x (i64 model id, u64 d3 checksum); n x kept i32 neighbour positions; n x kept f32
// similarities; u64 signature_checksum of everything before it.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "library/library_signatures.h"
#include "library/store.h"
#include "search/neighbourhood_rerank.h"

namespace inspire {

// library_blobs kind of the stored graph.
inline constexpr const char* kLibraryBlobGraph = "neighbourhood_graph";

// A decoded stored graph: the models it is over and the graph itself.
struct StoredGraph {
  std::vector<std::int64_t> model_ids;      // in id order; position = graph index
  std::vector<std::uint64_t> d3_checksums;  // signature_checksum of each model's d3 blob
  NeighbourhoodGraph graph;
};

// Encoding and decoding. from_bytes throws InputError for a truncated, damaged or
// inconsistent blob (it never returns a graph it could not check).
std::vector<std::uint8_t> stored_graph_to_bytes(const StoredGraph& stored);
StoredGraph stored_graph_from_bytes(const std::vector<std::uint8_t>& bytes);

// The stored graph of `store` when it was built over exactly `models` (the loaded set, in
// order; read_library_signatures) with `options`; otherwise nullopt, with `why_not` (when
// given) saying why in a few words ("none stored", "built over other models", ...). Never
// throws for a bad blob (that is a reason); throws InputError when the library cannot be read.
std::optional<NeighbourhoodGraph> read_stored_graph(const LibraryStore& store, const LibrarySignatures& models,
                                                    const RerankOptions& options, std::string* why_not = nullptr);

struct GraphUpdateOptions {
  RerankOptions rerank;        // the graph's options (LibraryIndex::load reads only the defaults)
  bool rebuild = false;        // build from scratch even when the stored graph could be updated
};

struct GraphUpdateResult {
  enum class Action {
    kCurrent,  // the stored graph was already built over the library's models: nothing written
    kUpdated,  // made from the stored graph of the library's previous version, and stored
    kBuilt,    // built from scratch (none stored, other options, or cheaper so), and stored
  };
  Action action = Action::kCurrent;
  int models = 0;                      // models of the graph
  int rows_scanned = 0;                // similarity rows computed in full
  long long strided_similarities = 0;  // similarities computed for the median distance alone
  double seconds = 0;                  // wall time, reading the signatures included
};

// "current", "updated" or "built".
const char* to_string(GraphUpdateResult::Action action);

// Brings the stored graph of `store` (open for writing) up to date with its models: nothing
// when it is current, else updated from the stored one (NeighbourhoodGraph::update: rows of
// new and changed models and of models that lost a neighbour, plus the median) or built, and
// written in one statement. Parallel (TBB, the caller's limits). Call it after the models are
// written; a concurrent writer at worst leaves a graph that readers see is not theirs. Throws
// InputError when the library cannot be read or written.
GraphUpdateResult update_stored_graph(LibraryStore& store, const GraphUpdateOptions& options = {});

}  // namespace inspire
