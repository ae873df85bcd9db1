#include "geometry/knn.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nanoflann.hpp>
#include <string>

#include "core/error.h"

namespace inspire {

namespace {

// nanoflann dataset adaptor over a contiguous row-major float buffer.
struct FlatCloud {
  const float* data = nullptr;
  size_t n = 0;
  size_t dim = 0;
  size_t kdtree_get_point_count() const { return n; }
  float kdtree_get_pt(size_t i, size_t d) const { return data[i * dim + d]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};

// Type-erased tree so that D = 3 and 4 get the fixed-dimension (faster) nanoflann code.
struct TreeBase {
  virtual ~TreeBase() = default;
  // bound2 > 0 starts the search with that worst distance instead of +inf (nanoflann's result
  // set reads its worst distance from the last slot, which stays untouched until k hits are in).
  virtual int knn(const float* q, int k, int* idx, float* d2, float bound2 = 0) const = 0;
  virtual void radius(const float* q, float r2, std::vector<std::pair<int, float>>& out) const = 0;
};

template <int DIM>
struct Tree final : TreeBase {
  using Dist = nanoflann::L2_Simple_Adaptor<float, FlatCloud, float, int>;
  using Index = nanoflann::KDTreeSingleIndexAdaptor<Dist, FlatCloud, DIM, int>;
  Index index;
  Tree(const FlatCloud& cloud, int dim, int leaf)
      : index(dim, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(static_cast<size_t>(leaf))) {}
  int knn(const float* q, int k, int* idx, float* d2, float bound2) const override {
    nanoflann::KNNResultSet<float, int, int> rs(k);
    rs.init(idx, d2);
    if (bound2 > 0) d2[k - 1] = bound2;
    index.findNeighbors(rs, q, nanoflann::SearchParams());
    return rs.size();
  }
  void radius(const float* q, float r2, std::vector<std::pair<int, float>>& out) const override {
    nanoflann::RadiusResultSet<float, int> rs(r2, out);
    index.findNeighbors(rs, q, nanoflann::SearchParams());
  }
};

}  // namespace

struct KnnIndex::Impl {
  std::vector<float> data;
  FlatCloud cloud;
  int n = 0;
  int dim = 0;
  std::unique_ptr<TreeBase> tree;
};

KnnIndex::KnnIndex(const float* data, int n, int dim, const KnnIndexOptions& options)
    : impl_(std::make_unique<Impl>()) {
  if (dim < 1) throw InputError("kNN index: dimension " + std::to_string(dim) + " is not positive");
  if (n < 0) throw InputError("kNN index: negative point count " + std::to_string(n));
  if (n > 0 && data == nullptr) throw InputError("kNN index: null point buffer for " + std::to_string(n) + " points");
  const size_t total = static_cast<size_t>(n) * static_cast<size_t>(dim);
  impl_->data.assign(data, data + total);
  for (size_t i = 0; i < total; ++i)
    if (!std::isfinite(impl_->data[i]))
      throw InputError("kNN index: point " + std::to_string(i / static_cast<size_t>(dim)) +
                       " has a NaN or infinite coordinate");
  impl_->n = n;
  impl_->dim = dim;
  impl_->cloud = FlatCloud{impl_->data.data(), static_cast<size_t>(n), static_cast<size_t>(dim)};
  if (n == 0) return;
  const int leaf = std::max(1, options.leaf_size);
  if (dim == 3)
    impl_->tree = std::make_unique<Tree<3>>(impl_->cloud, dim, leaf);
  else if (dim == 4)
    impl_->tree = std::make_unique<Tree<4>>(impl_->cloud, dim, leaf);
  else
    impl_->tree = std::make_unique<Tree<-1>>(impl_->cloud, dim, leaf);
}

KnnIndex::KnnIndex(const MatXf& points, const KnnIndexOptions& options)
    : KnnIndex(points.data(), static_cast<int>(points.rows()), static_cast<int>(points.cols()), options) {}

KnnIndex::KnnIndex(const MatX3f& points, const KnnIndexOptions& options)
    : KnnIndex(points.data(), static_cast<int>(points.rows()), 3, options) {}

KnnIndex::~KnnIndex() = default;
KnnIndex::KnnIndex(KnnIndex&&) noexcept = default;
KnnIndex& KnnIndex::operator=(KnnIndex&&) noexcept = default;

int KnnIndex::size() const { return impl_ ? impl_->n : 0; }
int KnnIndex::dim() const { return impl_ ? impl_->dim : 0; }
const float* KnnIndex::point(int i) const { return impl_->data.data() + static_cast<size_t>(i) * impl_->dim; }

int KnnIndex::knn(const float* query, int k, int* indices, float* dist2) const {
  if (!impl_ || !impl_->tree || k <= 0) return 0;
  return impl_->tree->knn(query, k, indices, dist2);
}

std::vector<KnnHit> KnnIndex::knn(const float* query, int k) const {
  std::vector<KnnHit> out;
  if (!impl_ || !impl_->tree || k <= 0) return out;
  k = std::min(k, impl_->n);
  std::vector<int> idx(static_cast<size_t>(k));
  std::vector<float> d2(static_cast<size_t>(k));
  const int got = impl_->tree->knn(query, k, idx.data(), d2.data());
  out.resize(static_cast<size_t>(got));
  for (int i = 0; i < got; ++i) out[static_cast<size_t>(i)] = {idx[static_cast<size_t>(i)], d2[static_cast<size_t>(i)]};
  return out;
}

std::vector<KnnHit> KnnIndex::radius(const float* query, float radius, bool sorted) const {
  std::vector<KnnHit> out;
  if (!impl_ || !impl_->tree || !(radius > 0)) return out;
  std::vector<std::pair<int, float>> hits;
  impl_->tree->radius(query, radius * radius, hits);
  if (sorted)
    std::sort(hits.begin(), hits.end(), [](const auto& a, const auto& b) {
      return a.second < b.second || (a.second == b.second && a.first < b.first);
    });
  out.reserve(hits.size());
  for (const auto& h : hits) out.push_back({h.first, h.second});
  return out;
}

KnnHit KnnIndex::nearest(const float* query) const {
  KnnHit h;
  if (!impl_ || !impl_->tree) return h;
  int idx = -1;
  float d2 = 0;
  if (impl_->tree->knn(query, 1, &idx, &d2) == 1) h = {idx, d2};
  return h;
}

KnnHit KnnIndex::nearest_below(const float* query, float max_dist2) const {
  KnnHit h;
  if (!impl_ || !impl_->tree || !(max_dist2 > 0)) return h;
  int idx = -1;
  float d2 = 0;
  if (impl_->tree->knn(query, 1, &idx, &d2, max_dist2) == 1) h = {idx, d2};
  return h;
}

float KnnIndex::bound_to(const float* query, int i) const {
  const float* p = point(i);
  double s = 0;
  for (int d = 0; d < impl_->dim; ++d) {
    const double t = static_cast<double>(query[d]) - p[d];
    s += t * t;
  }
  return static_cast<float>(s * (1.0 + 1e-5)) + 1e-30f;
}

std::vector<int> KnnIndex::knn_self(int k, std::vector<float>* dist2) const {
  const int n = size();
  if (k <= 0 || n == 0) {
    if (dist2) dist2->clear();
    return {};
  }
  std::vector<int> out(static_cast<size_t>(n) * static_cast<size_t>(k), -1);
  if (dist2) dist2->assign(out.size(), std::numeric_limits<float>::infinity());
  const int want = std::min(k + 1, n);
  tbb::parallel_for(tbb::blocked_range<int>(0, n, 64), [&](const tbb::blocked_range<int>& r) {
    std::vector<int> idx(static_cast<size_t>(want));
    std::vector<float> d2(static_cast<size_t>(want));
    for (int i = r.begin(); i != r.end(); ++i) {
      const int got = impl_->tree->knn(point(i), want, idx.data(), d2.data());
      // Drop the point itself (it may not come first when there are duplicates).
      int self = -1;
      for (int j = 0; j < got; ++j)
        if (idx[static_cast<size_t>(j)] == i) {
          self = j;
          break;
        }
      if (self < 0) self = got - 1;  // k+1 duplicates of i: drop the farthest instead
      int w = 0;
      for (int j = 0; j < got && w < k; ++j) {
        if (j == self) continue;
        const size_t o = static_cast<size_t>(i) * static_cast<size_t>(k) + static_cast<size_t>(w++);
        out[o] = idx[static_cast<size_t>(j)];
        if (dist2) (*dist2)[o] = d2[static_cast<size_t>(j)];
      }
    }
  });
  return out;
}

}  // namespace inspire
