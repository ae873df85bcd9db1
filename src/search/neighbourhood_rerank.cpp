#include "search/neighbourhood_rerank.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <limits>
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

// Row order: more similar first, ties by the lower index.
inline bool before(float sa, int a, float sb, int b) { return sa > sb || (sa == sb && a < b); }

// About this many library pairs are sampled for the median distance.
constexpr std::size_t kMedianPairs = 2000000;

// Row i of `neighbour` / `similarity` (kept entries: i itself, then its kept - 1 nearest
// others) from its full similarity row s (n values).
void fill_row(int i, const std::vector<float>& s, int n, std::size_t kept, int* neighbour, float* similarity) {
  std::vector<int> order;
  order.reserve(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j)
    if (j != i) order.push_back(j);
  const std::size_t others = std::min(kept - 1, order.size());
  std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(others), order.end(), [&](int a, int b) {
    return before(s[static_cast<std::size_t>(a)], a, s[static_cast<std::size_t>(b)], b);
  });
  neighbour[0] = i;
  similarity[0] = 1.0f;
  for (std::size_t k = 0; k < others; ++k) {
    neighbour[1 + k] = order[k];
    similarity[1 + k] = s[static_cast<std::size_t>(order[k])];
  }
}

void check_row(int i, const std::vector<float>& s, std::size_t n) {
  if (s.size() != n)
    throw InputError("rerank: similarity row " + std::to_string(i) + " has " + std::to_string(s.size()) +
                     " values, expected " + std::to_string(n));
}

// The median of the sampled distances (every row's samples, in any order).
float median_of(std::vector<std::vector<float>>& distance_sample) {
  std::vector<float> all;
  for (auto& d : distance_sample) all.insert(all.end(), d.begin(), d.end());
  float median = 1.0f;
  if (!all.empty()) {
    std::nth_element(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(all.size() / 2), all.end());
    median = all[all.size() / 2];
  }
  if (!(median > 1e-6f)) median = 1e-6f;  // all models identical
  return median;
}

}  // namespace

bool operator==(const RerankOptions& a, const RerankOptions& b) {
  return a.enabled == b.enabled && a.neighbours == b.neighbours && a.weight_scale == b.weight_scale &&
         a.raw_weight == b.raw_weight;
}

void NeighbourhoodGraph::median_pairs(int n, int i, int* first, int* stride) {
  const auto n_sz = static_cast<std::size_t>(std::max(n, 0));
  const std::size_t st = std::max<std::size_t>(1, n_sz * n_sz / kMedianPairs);
  *stride = static_cast<int>(std::min<std::size_t>(st, static_cast<std::size_t>(std::numeric_limits<int>::max())));
  const std::size_t f = static_cast<std::size_t>(i) + 1 + static_cast<std::size_t>(i) % st;
  *first = static_cast<int>(std::min<std::size_t>(f, n_sz));
}

void NeighbourhoodGraph::finish() {
  weight_.resize(similarity_.size());
  for (std::size_t k = 0; k < similarity_.size(); ++k)
    weight_[k] = neighbour_[k] < 0 ? 0.0f : edge_weight(similarity_[k], median_distance_, options_.weight_scale);
}

NeighbourhoodGraph NeighbourhoodGraph::build(int n, const RowFn& row, const RerankOptions& options) {
  check(options);
  NeighbourhoodGraph g;
  g.options_ = options;
  g.n_ = std::max(n, 0);
  if (g.n_ == 0) return g;
  g.kept_ = std::min(options.neighbours + 2, g.n_);
  const auto n_sz = static_cast<std::size_t>(g.n_);
  const auto kept = static_cast<std::size_t>(g.kept_);
  g.neighbour_.assign(n_sz * kept, -1);
  g.similarity_.assign(n_sz * kept, 0.0f);
  std::vector<std::vector<float>> distance_sample(n_sz);
  tbb::parallel_for(0, g.n_, [&](int i) {
    const std::vector<float> s = row(i);
    check_row(i, s, n_sz);
    const std::size_t base = static_cast<std::size_t>(i) * kept;
    fill_row(i, s, g.n_, kept, g.neighbour_.data() + base, g.similarity_.data() + base);
    int first = 0, stride = 1;
    median_pairs(g.n_, i, &first, &stride);
    auto& ds = distance_sample[static_cast<std::size_t>(i)];
    for (std::size_t j = static_cast<std::size_t>(first); j < n_sz; j += static_cast<std::size_t>(stride))
      ds.push_back(1.0f - std::clamp(s[j], 0.0f, 1.0f));
  });
  g.median_distance_ = median_of(distance_sample);
  g.finish();
  return g;
}

NeighbourhoodGraph NeighbourhoodGraph::update(const NeighbourhoodGraph& previous, const std::vector<int>& previous_of,
                                              int n, const RowFn& row, const StridedRowFn& strided,
                                              const RerankOptions& options, UpdateStats* stats) {
  check(options);
  UpdateStats local;
  UpdateStats& st = stats ? *stats : local;
  st = {};
  n = std::max(n, 0);
  if (previous_of.size() != static_cast<std::size_t>(n))
    throw InputError("rerank: update given " + std::to_string(previous_of.size()) + " previous positions for " +
                     std::to_string(n) + " models");
  const int last_valid = previous.n_;
  int last = -1;
  for (int p : previous_of) {
    if (p < 0) continue;
    if (p >= last_valid || p <= last) throw InputError("rerank: update given previous positions out of range or out of order");
    last = p;
  }
  auto rebuild = [&] {
    st.rebuilt = true;
    st.rows_scanned = n;
    return build(n, row, options);
  };
  if (n == 0 || previous.n_ == 0 || !(previous.options_ == options)) return rebuild();

  const auto n_sz = static_cast<std::size_t>(n);
  const auto kept = static_cast<std::size_t>(std::min(options.neighbours + 2, n));
  const auto prev_kept = static_cast<std::size_t>(previous.kept_);
  std::vector<int> now_of(static_cast<std::size_t>(previous.n_), -1);  // previous position -> new, -1: gone
  for (int i = 0; i < n; ++i)
    if (previous_of[static_cast<std::size_t>(i)] >= 0) now_of[static_cast<std::size_t>(previous_of[static_cast<std::size_t>(i)])] = i;

  // Rows scanned in full: new models, and models one of whose stored neighbours is gone.
  std::vector<int> added, full;
  std::vector<char> is_full(n_sz, 0);
  for (int i = 0; i < n; ++i) {
    const int p = previous_of[static_cast<std::size_t>(i)];
    bool scan = p < 0;
    if (p >= 0)
      for (std::size_t t = 1; t < prev_kept && !scan; ++t) {
        const int j = previous.neighbour_[static_cast<std::size_t>(p) * prev_kept + t];
        scan = j < 0 || now_of[static_cast<std::size_t>(j)] < 0;
      }
    if (p < 0) added.push_back(i);
    if (scan) {
      full.push_back(i);
      is_full[static_cast<std::size_t>(i)] = 1;
    }
  }
  long long strided_pairs = 0;
  for (int i = 0; i < n; ++i) {
    if (is_full[static_cast<std::size_t>(i)]) continue;
    int first = 0, stride = 1;
    median_pairs(n, i, &first, &stride);
    if (first < n) strided_pairs += (n - 1 - first) / stride + 1;
  }
  // A full build computes n^2 similarities; the strided ones cost about twice theirs.
  if (static_cast<double>(full.size()) * n + 2.0 * static_cast<double>(strided_pairs) >= static_cast<double>(n) * n)
    return rebuild();

  NeighbourhoodGraph g;
  g.options_ = options;
  g.n_ = n;
  g.kept_ = static_cast<int>(kept);
  g.neighbour_.assign(n_sz * kept, -1);
  g.similarity_.assign(n_sz * kept, 0.0f);
  std::vector<std::vector<float>> distance_sample(n_sz);
  auto sample_from_full = [&](int i, const std::vector<float>& s) {
    int first = 0, stride = 1;
    median_pairs(n, i, &first, &stride);
    auto& ds = distance_sample[static_cast<std::size_t>(i)];
    for (std::size_t j = static_cast<std::size_t>(first); j < n_sz; j += static_cast<std::size_t>(stride))
      ds.push_back(1.0f - std::clamp(s[j], 0.0f, 1.0f));
  };

  // Kept rows: the stored neighbours (all still there, in the same order under the new
  // positions), into which the new models are merged below.
  const std::size_t capacity = kept - 1;  // others per row
  std::vector<std::vector<std::pair<float, int>>> merged(n_sz);
  for (int i = 0; i < n; ++i) {
    if (is_full[static_cast<std::size_t>(i)]) continue;
    const auto p = static_cast<std::size_t>(previous_of[static_cast<std::size_t>(i)]);
    auto& m = merged[static_cast<std::size_t>(i)];
    for (std::size_t t = 1; t < prev_kept; ++t)
      m.emplace_back(previous.similarity_[p * prev_kept + t], now_of[static_cast<std::size_t>(previous.neighbour_[p * prev_kept + t])]);
  }

  // Full rows, in chunks (their similarities to the kept rows are merged chunk by chunk).
  constexpr std::size_t kChunk = 64;
  std::vector<std::vector<float>> rows;
  for (std::size_t c0 = 0; c0 < full.size(); c0 += kChunk) {
    const std::size_t c1 = std::min(full.size(), c0 + kChunk);
    rows.assign(c1 - c0, {});
    tbb::parallel_for(c0, c1, [&](std::size_t c) {
      const int i = full[c];
      std::vector<float> s = row(i);
      check_row(i, s, n_sz);
      const std::size_t base = static_cast<std::size_t>(i) * kept;
      fill_row(i, s, n, kept, g.neighbour_.data() + base, g.similarity_.data() + base);
      sample_from_full(i, s);
      rows[c - c0] = std::move(s);
    });
    // Similarities are symmetric: row a's value at i is i's similarity to a.
    tbb::parallel_for(0, n, [&](int i) {
      if (is_full[static_cast<std::size_t>(i)]) return;
      auto& m = merged[static_cast<std::size_t>(i)];
      for (std::size_t c = c0; c < c1; ++c) {
        const int a = full[c];
        if (previous_of[static_cast<std::size_t>(a)] >= 0) continue;  // a kept model: already in (or rightly out of) the row
        const float s = rows[c - c0][static_cast<std::size_t>(i)];
        if (m.size() == capacity && !before(s, a, m.back().first, m.back().second)) continue;
        auto at = std::find_if(m.begin(), m.end(), [&](const std::pair<float, int>& e) { return before(s, a, e.first, e.second); });
        m.insert(at, {s, a});
        if (m.size() > capacity) m.pop_back();
      }
    });
  }
  st.rows_scanned = static_cast<int>(full.size());

  // Kept rows written out, and their median samples computed.
  std::atomic<long long> strided_done{0};
  tbb::parallel_for(0, n, [&](int i) {
    if (is_full[static_cast<std::size_t>(i)]) return;
    const std::size_t base = static_cast<std::size_t>(i) * kept;
    g.neighbour_[base] = i;
    g.similarity_[base] = 1.0f;
    const auto& m = merged[static_cast<std::size_t>(i)];
    for (std::size_t t = 0; t < m.size(); ++t) {
      g.neighbour_[base + 1 + t] = m[t].second;
      g.similarity_[base + 1 + t] = m[t].first;
    }
    int first = 0, stride = 1;
    median_pairs(n, i, &first, &stride);
    if (first >= n) return;
    const std::vector<float> s = strided(i, first, stride);
    const auto want = static_cast<std::size_t>((n - 1 - first) / stride + 1);
    if (s.size() != want)
      throw InputError("rerank: strided row " + std::to_string(i) + " has " + std::to_string(s.size()) +
                       " values, expected " + std::to_string(want));
    auto& ds = distance_sample[static_cast<std::size_t>(i)];
    for (float v : s) ds.push_back(1.0f - std::clamp(v, 0.0f, 1.0f));
    strided_done += static_cast<long long>(s.size());
  });
  st.strided_similarities = strided_done;
  g.median_distance_ = median_of(distance_sample);
  g.finish();
  return g;
}

NeighbourhoodGraph NeighbourhoodGraph::from_parts(int n, int kept, std::vector<int> neighbours,
                                                  std::vector<float> similarities, float median_distance,
                                                  const RerankOptions& options) {
  check(options);
  if (n < 0) throw InputError("neighbourhood graph: negative model count");
  const int want_kept = n == 0 ? 0 : std::min(options.neighbours + 2, n);
  if (kept != want_kept)
    throw InputError("neighbourhood graph: " + std::to_string(kept) + " neighbours per model, expected " +
                     std::to_string(want_kept));
  const std::size_t cells = static_cast<std::size_t>(n) * static_cast<std::size_t>(kept);
  if (neighbours.size() != cells || similarities.size() != cells)
    throw InputError("neighbourhood graph: arrays of the wrong size");
  for (std::size_t c = 0; c < cells; ++c) {
    const int j = neighbours[c];
    const std::size_t i = c / static_cast<std::size_t>(kept);
    const bool self = c % static_cast<std::size_t>(kept) == 0;
    if (j < 0 || j >= n || (self != (static_cast<std::size_t>(j) == i)))
      throw InputError("neighbourhood graph: model " + std::to_string(i) + " has a bad neighbour");
    if (!(similarities[c] >= 0.0f && similarities[c] <= 1.0f))
      throw InputError("neighbourhood graph: model " + std::to_string(i) + " has a similarity outside [0, 1]");
  }
  if (!(median_distance > 0.0f) || !std::isfinite(median_distance))
    throw InputError("neighbourhood graph: bad median distance");
  NeighbourhoodGraph g;
  g.options_ = options;
  g.n_ = n;
  g.kept_ = kept;
  g.neighbour_ = std::move(neighbours);
  g.similarity_ = std::move(similarities);
  g.median_distance_ = median_distance;
  g.finish();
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
