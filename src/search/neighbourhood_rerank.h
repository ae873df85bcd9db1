// Re-ranking of a similarity scan by shared neighbourhoods on the library's kNN graph.
//
// Follows Donoser & Bischof, "Diffusion Processes for Retrieval Revisited" (CVPR 2013): the
// library's pairwise similarities become a sparse kNN graph whose rows are turned into
// transition probabilities, and the query is compared with a library model through their
// neighbourhoods rather than directly: score(q, x) = sum_j P_q(j) P_x(j) (one diffusion step,
// the "P P^T" update of their framework). Two shapes of one class that D3 sees as only fairly
// similar usually share many close neighbours, so a class is pulled together in the ranking.
// This is not in the InspireMe paper (which ranks by raw D3 similarity); the raw ranking is
// kept with RerankOptions::enabled = false.
//
// The query's own row uses only its similarities to library models; the library graph never
// contains the query, and exclude() leaves one model out of it (leave-one-out evaluation), so
// the figures below are honest for a query that is not in the library.
//
// Leave-one-out retrieval on the 304 LPSB models (default D3, NN / FT / ST / DCG):
//   raw D3 similarity                 0.918 / 0.620 / 0.754 / 0.861
//   k 5,  weight_scale 4              0.918 / 0.650 / 0.790 / 0.875
//   k 10, weight_scale 4              0.914 / 0.685 / 0.843 / 0.887
//   k 10, weight_scale 8 (default)    0.928 / 0.680 / 0.836 / 0.886
//   k 15, weight_scale 4              0.911 / 0.681 / 0.835 / 0.888
// Also tried: average query expansion (Chum et al. 2007; best FT 0.635), local scaling of
// distances (Zelnik-Manor & Perona; FT 0.629), fusing D2 into D3 (FT 0.624).
#pragma once

#include <functional>
#include <vector>

namespace inspire {

struct RerankOptions {
  bool enabled = true;        // false: keep the raw similarity ranking (paper)
  int neighbours = 10;        // k: neighbours of the query's row; library rows hold k + 1
                              // (the model itself and its k nearest), in [1, 200]
  float weight_scale = 8.0f;  // edge weight exp(-weight_scale (d / median d)^2), d = 1 - similarity,
                              // median over all library pairs (> 0)
  float raw_weight = 1e-3f;   // score = neighbourhood score + raw_weight * raw similarity, which
                              // orders models that share no neighbour with the query ([0, 1])
};

// The library side of the re-ranking: every model's nearest neighbours (k + 2 kept, so one
// can be left out) and the median library distance. Built once per library (or made from a
// previous version of the library's graph by update(), or read back from its parts); owns its
// arrays; immutable after build, so every const method is safe from several threads at once.
class NeighbourhoodGraph {
 public:
  NeighbourhoodGraph() = default;

  // Similarities of model i to every model (n values in [0, 1], the diagonal ignored).
  using RowFn = std::function<std::vector<float>(int i)>;
  // Similarities of model i to models first, first + stride, ... (those < n), in that order:
  // the pairs the median distance is taken over (see median_pairs()).
  using StridedRowFn = std::function<std::vector<float>(int i, int first, int stride)>;

  // `row(i)` returns the similarities of model i to every model. Calls row(0..n-1) in
  // parallel (it must be thread-safe). O(n^2) similarities in all. Throws InputError for bad
  // options or a row of the wrong size.
  static NeighbourhoodGraph build(int n, const RowFn& row, const RerankOptions& options = {});

  // What update() did.
  struct UpdateStats {
    bool rebuilt = false;   // built from scratch (no usable previous graph, or cheaper so)
    int rows_scanned = 0;   // models whose full similarity row was computed
    long long strided_similarities = 0;  // similarities computed for the median alone
  };

  // The graph of a changed library, equal to build(n, row, options) bit for bit, made from
  // `previous`, the graph of the library before the change. previous_of[i] (n values) is
  // model i's position in `previous`, or -1 when it is new or its signature changed; models of
  // `previous` no position maps to were removed. Both orders must agree: i < j with both
  // mapped implies previous_of[i] < previous_of[j] (as positions in id order do). Similarities
  // must be symmetric (row(a)[i] == row(i)[a], as SignatureIndex scans are). Only the
  // rows of new models and of models that lost a neighbour are scanned in full; the others
  // merge the new models into their stored neighbours; the median distance is taken again
  // over its sampled pairs (at most about 2 million similarities: `strided`). Rebuilds from
  // scratch when `previous` has other options or when that is cheaper. `row` and `strided`
  // are called in parallel (thread-safe). Throws InputError as build, and for a previous_of of
  // the wrong size or out of order.
  static NeighbourhoodGraph update(const NeighbourhoodGraph& previous, const std::vector<int>& previous_of, int n,
                                   const RowFn& row, const StridedRowFn& strided, const RerankOptions& options = {},
                                   UpdateStats* stats = nullptr);

  // A graph from its stored parts (as neighbours() etc. gave them). Checks their sizes and
  // ranges (a neighbour index in [0, n), each row starting with the model itself, similarities
  // in [0, 1], median > 0); throws InputError for parts that do not fit.
  static NeighbourhoodGraph from_parts(int n, int kept, std::vector<int> neighbours, std::vector<float> similarities,
                                       float median_distance, const RerankOptions& options);

  // For row i of a library of n models, the first column of the median's sampled pairs and
  // the stride between them (columns first, first + stride, ... < n). Sampling is over the
  // upper triangle only; about 2 million pairs at most.
  static void median_pairs(int n, int i, int* first, int* stride);

  int size() const { return n_; }
  int kept() const { return kept_; }
  const RerankOptions& options() const { return options_; }
  float median_distance() const { return median_distance_; }
  // n by kept(): each model's neighbours, nearest first, the model itself first (-1: none).
  const std::vector<int>& neighbours() const { return neighbour_; }
  // n by kept(): their similarities to the model (1 for itself).
  const std::vector<float>& similarities() const { return similarity_; }

  // Re-ranked scores of a query (n values, higher is better) from its raw similarities to the
  // n library models (`query_similarity`, n values). `exclude` (-1: none) is a model left out
  // of the library, as if it were not indexed: it is not a neighbour of anyone and its own
  // score is meaningless. Returns query_similarity unchanged when the graph is empty or
  // disabled. Throws InputError when the size does not match.
  std::vector<float> rerank(const std::vector<float>& query_similarity, int exclude = -1) const;

 private:
  // Edge weights from the similarities and the median.
  void finish();

  int n_ = 0;
  int kept_ = 0;                        // neighbours stored per row (k + 2, at most n)
  RerankOptions options_;
  float median_distance_ = 1.0f;
  std::vector<int> neighbour_;          // n by kept_, nearest first, the model itself first
  std::vector<float> similarity_;       // n by kept_, similarity to the row's model
  std::vector<float> weight_;           // n by kept_, unnormalized edge weights
};

bool operator==(const RerankOptions& a, const RerankOptions& b);

}  // namespace inspire
