// Exact k-nearest-neighbour and radius search over N points in any dimension D (a k-d tree,
// nanoflann behind a PImpl). Build once, query many times.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "core/mesh.h"

namespace inspire {

// N by D row-major float points (rows are contiguous D-vectors).
using MatXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// One search hit: the point's row index and its squared Euclidean distance to the query.
struct KnnHit {
  int index = -1;
  float dist2 = 0;
};

struct KnnIndexOptions {
  int leaf_size = 10;  // k-d tree leaf size (nanoflann's leaf_max_size); 10 to 20 is fastest
};

// Exact Euclidean kNN / radius index over a copy of N by D points.
// Owns its copy of the points and the tree; queries are const and safe to run concurrently from
// any number of threads; construction and assignment are not.
class KnnIndex {
 public:
  // Copies `n` points of dimension `dim` from `data` (n * dim floats, point i at data[i*dim]).
  // Throws InputError when dim < 1, n < 0, data is null while n > 0, or a coordinate is NaN or
  // infinite. n == 0 gives an empty index whose queries return no hits.
  KnnIndex(const float* data, int n, int dim, const KnnIndexOptions& options = {});
  // Convenience: N by D points (any D).
  explicit KnnIndex(const MatXf& points, const KnnIndexOptions& options = {});
  // Convenience: N by 3 points (positions of a SampleSet, mesh vertices).
  explicit KnnIndex(const MatX3f& points, const KnnIndexOptions& options = {});
  ~KnnIndex();
  KnnIndex(KnnIndex&&) noexcept;
  KnnIndex& operator=(KnnIndex&&) noexcept;
  KnnIndex(const KnnIndex&) = delete;
  KnnIndex& operator=(const KnnIndex&) = delete;

  int size() const;
  int dim() const;
  // The stored point i (dim() floats).
  const float* point(int i) const;

  // The min(k, size()) nearest points to `query` (dim() floats), nearest first, written to
  // `indices` and `dist2` (each with room for k). Returns the number written. k <= 0 gives 0.
  int knn(const float* query, int k, int* indices, float* dist2) const;
  // Same, as a vector of hits, nearest first.
  std::vector<KnnHit> knn(const float* query, int k) const;
  // Every point with Euclidean distance < radius from `query`, nearest first (radius <= 0
  // gives none); sorted = false skips the ordering (faster; order then unspecified).
  std::vector<KnnHit> radius(const float* query, float radius, bool sorted = true) const;
  // The nearest point to `query` (index -1 when the index is empty).
  KnnHit nearest(const float* query) const;

  // The nearest point with squared distance below max_dist2 (index -1 when there is none), the
  // search pruned by that bound from the start: for callers that drop farther matches anyway,
  // or that know a candidate (bound_to) such as last iteration's match.
  KnnHit nearest_below(const float* query, float max_dist2) const;
  // Squared distance between `query` and the stored point i, inflated to cover the tree's own
  // rounding: nearest_below(query, bound_to(query, i)) always finds a point (i or a nearer one).
  float bound_to(const float* query, int i) const;

  // For every stored point, its k nearest other stored points (itself excluded), nearest first:
  // size() by k row-major indices (and squared distances when dist2 is given); rows of points
  // with fewer than k others are padded with -1 (and +inf). Runs in parallel (TBB).
  std::vector<int> knn_self(int k, std::vector<float>* dist2 = nullptr) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace inspire
