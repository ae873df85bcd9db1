// An opened library, ready for queries: model records and their global signatures loaded
// once into contiguous scan indices (build once, query many). Models are ranked by the fused
// similarity of search/global_index.h (D3 with the panorama when every model has one; D3
// alone for an older library until `inspire index` adds the panoramas).
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "descriptors/histogram_pyramid.h"
#include "descriptors/panorama.h"
#include "library/library_signatures.h"
#include "library/store.h"
#include "search/global_index.h"
#include "search/mmr.h"
#include "search/neighbourhood_rerank.h"

namespace inspire {

struct SearchOptions {
  int top = 12;                  // results to return
  float lambda = 0.3f;           // MMR diversity coefficient (paper: 0.3); 1 = plain ranking
  int candidates = 0;            // how many of the best-ranked models MMR may reorder; 0 = 3 * top.
                                 // The paper leaves the pool open; with lambda 0.3 a pool of 100
                                 // let MMR promote models ranked ~90th on the demo library, while
                                 // 3 * top keeps every pick within the relevant head of the ranking.
  bool use_d2 = false;           // rank by the D2 baseline instead of the fused similarity
  bool rerank = true;            // D3: order by shared kNN-graph neighbourhoods (search/
                                 // neighbourhood_rerank.h; LPSB NN / FT 0.918 / 0.620 ->
                                 // 0.928 / 0.680); false: raw D3 similarity (paper)
  std::int64_t exclude_id = -1;  // leave this model out (leave-one-out queries)
};

struct SearchHit {
  int index = 0;             // position in LibraryIndex::models()
  std::int64_t model_id = 0; // library model id
  float similarity = 0;      // fused (search/global_index.h; or D2) similarity to the query, [0, 1]
  int relevance_rank = 0;    // 1-based rank before diversification (after re-ranking)
};

struct SearchResult {
  std::vector<SearchHit> hits;  // diversified order
  double scan_ms = 0;           // time of the similarity scan over the whole library
};

// Owns its records and signature arrays; immutable after load, so every const method is
// safe to call from several threads at once.
class LibraryIndex {
 public:
  // Loads every model of `store` that has signatures (and, when `keep` is given, for which
  // keep(record) is true). A model whose stored signature is damaged is left out and listed
  // in damaged(); the rest of the library is served. The D3 neighbourhood graph for
  // re-ranking is read from the library when `inspire index` stored it for exactly these
  // models (library/stored_graph.h); otherwise it is built (n scans of the library) and
  // graph_note() says why.
  static LibraryIndex load(const LibraryStore& store, const std::function<bool(const ModelRecord&)>& keep = {});
  // Builds an index from signatures in memory (eval, tests); records may be synthetic. Builds
  // the neighbourhood graph for re-ranking (n scans of the library). `panoramas`: none, or
  // one per record (an empty one: that model has none).
  static LibraryIndex from_signatures(std::vector<ModelRecord> records, std::vector<Signature> d3,
                                      std::vector<Signature> d2, const RerankOptions& rerank = {});
  static LibraryIndex from_signatures(std::vector<ModelRecord> records, std::vector<Signature> d3,
                                      std::vector<Signature> d2, std::vector<Panorama> panoramas,
                                      const RerankOptions& rerank = {});
  // The same with a graph made already over these signatures (its size must match; throws
  // InputError otherwise).
  static LibraryIndex from_signatures(std::vector<ModelRecord> records, std::vector<Signature> d3,
                                      std::vector<Signature> d2, NeighbourhoodGraph graph,
                                      std::vector<Panorama> panoramas = {});

  const std::vector<ModelRecord>& models() const { return records_; }
  // Models left out at load because their signatures were damaged (`inspire index` remakes them).
  const std::vector<DamagedModel>& damaged() const { return damaged_; }
  // Whether load() read the neighbourhood graph stored in the library (false: built here).
  bool graph_stored() const { return graph_stored_; }
  // Empty, or one line saying why load() built the graph instead of reading it, and that
  // `inspire index` on the library stores it.
  const std::string& graph_note() const { return graph_note_; }
  int size() const { return static_cast<int>(records_.size()); }
  const Signature& d3(int i) const { return d3_[static_cast<std::size_t>(i)]; }
  const Signature& d2(int i) const { return d2_[static_cast<std::size_t>(i)]; }
  // Model i's panorama (empty when it has none).
  const Panorama& panorama(int i) const { return panorama_[static_cast<std::size_t>(i)]; }
  // The scan indices (per-descriptor scans, whether they fuse, bytes held).
  const GlobalIndex& global_index() const { return *index_; }

  // Raw D3 (or D2) similarity of the query to every model, in models() order.
  std::vector<float> scan(const Signature& query, bool use_d2 = false) const;
  // The fused similarity (search/global_index.h) of the query to every model: D3 alone when
  // the library or the query has no panoramas.
  std::vector<float> similarity(const Signature& query_d3, const Panorama& query_panorama) const;
  // The relevance scores search() ranks by: the fused similarity re-ranked by the
  // neighbourhood graph (higher is better; not a similarity), leaving model index `exclude`
  // (-1: none) out of the library. With use_d2 the D2 scan; with rerank off, the plain
  // similarity.
  std::vector<float> ranking_scores(const Signature& query_d3, const Signature& query_d2, const Panorama& query_panorama,
                                    bool use_d2, bool rerank, int exclude = -1) const;
  // The same for a query of one signature (D3, or D2 with use_d2) and no panorama.
  std::vector<float> ranking_scores(const Signature& query, bool use_d2, bool rerank, int exclude = -1) const;
  // The same re-ranking applied to a similarity already made (similarity() of this index).
  std::vector<float> rerank(const std::vector<float>& similarity, int exclude = -1) const;
  // Ranks the library by similarity to the query and diversifies the top candidates with
  // MMR (paper section 2).
  SearchResult search(const Signature& query_d3, const Signature& query_d2, const SearchOptions& options,
                      const Panorama& query_panorama = {}) const;

 private:
  // Records, signatures and scan indices, without the graph.
  static LibraryIndex with_indices(std::vector<ModelRecord> records, std::vector<Signature> d3, std::vector<Signature> d2,
                                   std::vector<Panorama> panoramas);

  std::vector<ModelRecord> records_;
  std::vector<DamagedModel> damaged_;
  bool graph_stored_ = false;
  std::string graph_note_;
  std::vector<Signature> d3_, d2_;
  std::vector<Panorama> panorama_;
  std::shared_ptr<GlobalIndex> index_;
  std::shared_ptr<NeighbourhoodGraph> graph_;
};

}  // namespace inspire
