#include "search/neighbourhood_rerank.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "core/error.h"

namespace inspire {

namespace {

void check(const RerankOptions& o) {
  if (o.neighbours < 1 || o.neighbours > 200)
    throw InputError("rerank: neighbours must be in [1, 200], got " + std::to_string(o.neighbours));
  if (!(o.weight_scale > 0) || !std::isfinite(o.weight_scale))
    throw InputError("rerank: weight_scale must be > 0");
  if (!(o.raw_weight >= 0 && o.raw_weight <= 1)) throw InputError("rerank: raw_weight must be in [0, 1]");
}

// Edge weight of a similarity s, given the median library distance.
inline float edge_weight(float s, float median, float scale) {
  const float d = (1.0f - std::clamp(s, 0.0f, 1.0f)) / median;
  return std::exp(-scale * d * d);
}

}  // namespace

NeighbourhoodGraph NeighbourhoodGraph::build(int n, const std::function<std::vector<float>(int)>& row,
                                             const RerankOptions& options) {
  check(options);
  NeighbourhoodGraph g;
  g.options_ = options;
  g.n_ = std::max(n, 0);
  if (g.n_ == 0) return g;
  g.kept_ = std::min(options.neighbours + 2, g.n_);
  const auto n_sz = static_cast<std::size_t>(g.n_);
  const auto kept = static_cast<std::size_t>(g.kept_);
  g.neighbour_.assign(n_sz * kept, -1);
  std::vector<float> sims(n_sz * kept, 0.0f);
  // About 2 million distances are plenty for the median; stride the columns beyond that.
  const std::size_t stride = std::max<std::size_t>(1, n_sz * n_sz / 2000000);
  std::vector<std::vector<float>> distance_sample(n_sz);
  tbb::parallel_for(0, g.n_, [&](int i) {
    const std::vector<float> s = row(i);
    if (s.size() != n_sz)
      throw InputError("rerank: similarity row " + std::to_string(i) + " has " + std::to_string(s.size()) +
                       " values, expected " + std::to_string(n_sz));
    std::vector<int> order;
    order.reserve(n_sz);
    for (int j = 0; j < g.n_; ++j)
      if (j != i) order.push_back(j);
    const std::size_t others = std::min(kept - 1, order.size());
    std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(others), order.end(),
                      [&](int a, int b) { return s[static_cast<std::size_t>(a)] > s[static_cast<std::size_t>(b)] ||
                                                 (s[static_cast<std::size_t>(a)] == s[static_cast<std::size_t>(b)] && a < b); });
    const std::size_t base = static_cast<std::size_t>(i) * kept;
    g.neighbour_[base] = i;
    sims[base] = 1.0f;
    for (std::size_t k = 0; k < others; ++k) {
      g.neighbour_[base + 1 + k] = order[k];
      sims[base + 1 + k] = s[static_cast<std::size_t>(order[k])];
    }
    auto& ds = distance_sample[static_cast<std::size_t>(i)];
    for (std::size_t j = static_cast<std::size_t>(i) + 1 + (static_cast<std::size_t>(i) % stride); j < n_sz; j += stride)
      ds.push_back(1.0f - std::clamp(s[j], 0.0f, 1.0f));
  });
  std::vector<float> all;
  for (auto& d : distance_sample) all.insert(all.end(), d.begin(), d.end());
  if (!all.empty()) {
    std::nth_element(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(all.size() / 2), all.end());
    g.median_distance_ = all[all.size() / 2];
  }
  if (!(g.median_distance_ > 1e-6f)) g.median_distance_ = 1e-6f;  // all models identical
  g.weight_.resize(sims.size());
  for (std::size_t k = 0; k < sims.size(); ++k)
    g.weight_[k] = g.neighbour_[k] < 0 ? 0.0f : edge_weight(sims[k], g.median_distance_, options.weight_scale);
  return g;
}

std::vector<float> NeighbourhoodGraph::rerank(const std::vector<float>& query_similarity, int exclude) const {
  if (query_similarity.size() != static_cast<std::size_t>(n_))
    throw InputError("rerank: the query has " + std::to_string(query_similarity.size()) +
                     " similarities for a library of " + std::to_string(n_));
  if (!options_.enabled || n_ == 0) return query_similarity;
  const auto n_sz = static_cast<std::size_t>(n_);
  const auto kept = static_cast<std::size_t>(kept_);

  // The query's row: its k most similar library models (never `exclude`), normalized.
  std::vector<int> order;
  order.reserve(n_sz);
  for (int j = 0; j < n_; ++j)
    if (j != exclude) order.push_back(j);
  const std::size_t k = std::min(static_cast<std::size_t>(options_.neighbours), order.size());
  std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(k), order.end(), [&](int a, int b) {
    return query_similarity[static_cast<std::size_t>(a)] > query_similarity[static_cast<std::size_t>(b)] ||
           (query_similarity[static_cast<std::size_t>(a)] == query_similarity[static_cast<std::size_t>(b)] && a < b);
  });
  std::vector<float> query_row(n_sz, 0.0f);
  float query_mass = 0;
  for (std::size_t t = 0; t < k; ++t) {
    const float w = edge_weight(query_similarity[static_cast<std::size_t>(order[t])], median_distance_, options_.weight_scale);
    query_row[static_cast<std::size_t>(order[t])] = w;
    query_mass += w;
  }
  if (!(query_mass > 0)) return query_similarity;

  // Each library row: its first k + 1 neighbours other than `exclude`, normalized.
  const std::size_t row_len = std::min(static_cast<std::size_t>(options_.neighbours) + 1, kept);
  std::vector<float> score(n_sz, -1.0f);
  for (std::size_t x = 0; x < n_sz; ++x) {
    if (static_cast<int>(x) == exclude) continue;
    float mass = 0, dot = 0;
    std::size_t used = 0;
    for (std::size_t t = 0; t < kept && used < row_len; ++t) {
      const int j = neighbour_[x * kept + t];
      if (j < 0 || j == exclude) continue;
      const float w = weight_[x * kept + t];
      mass += w;
      dot += w * query_row[static_cast<std::size_t>(j)];
      ++used;
    }
    const float neighbourhood = mass > 0 ? dot / (mass * query_mass) : 0.0f;
    score[x] = neighbourhood + options_.raw_weight * query_similarity[x];
  }
  return score;
}

}  // namespace inspire
