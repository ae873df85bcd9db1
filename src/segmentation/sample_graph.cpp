#include "segmentation/sample_graph.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <unordered_map>

#include "core/error.h"
#include "geometry/knn.h"

namespace inspire {

namespace {

void finish_graph(SampleGraph& g, const MatX3f* positions, const std::vector<float>* sdf4, const MatX3f* normals) {
  auto& e = g.edges;
  std::sort(e.begin(), e.end(), [](const SampleGraphEdge& x, const SampleGraphEdge& y) {
    return x.a < y.a || (x.a == y.a && x.b < y.b);
  });
  e.erase(std::unique(e.begin(), e.end(),
                      [](const SampleGraphEdge& x, const SampleGraphEdge& y) { return x.a == y.a && x.b == y.b; }),
          e.end());
  double sum = 0;
  for (auto& edge : e) {
    if (positions) {
      const Vec3 d = positions->row(edge.a) - positions->row(edge.b);
      edge.spatial_dist = d.norm();
      float f2 = d.squaredNorm();
      if (sdf4) {
        const float s = (*sdf4)[static_cast<size_t>(edge.a)] - (*sdf4)[static_cast<size_t>(edge.b)];
        f2 += s * s;
      }
      edge.feature_dist = std::sqrt(f2);
      if (normals && edge.spatial_dist > 0) {
        const Vec3 dn = normals->row(edge.a) - normals->row(edge.b);
        edge.bend = -dn.dot(d) / edge.spatial_dist;  // d = x_a - x_b
      }
    }
    sum += edge.spatial_dist;
  }
  g.mean_spatial_edge = e.empty() ? 0.0f : static_cast<float>(sum / static_cast<double>(e.size()));
  const size_t n = static_cast<size_t>(g.num_nodes);
  g.offset.assign(n + 1, 0);
  for (const auto& edge : e) {
    ++g.offset[static_cast<size_t>(edge.a) + 1];
    ++g.offset[static_cast<size_t>(edge.b) + 1];
  }
  for (size_t i = 0; i < n; ++i) g.offset[i + 1] += g.offset[i];
  g.adj.assign(static_cast<size_t>(g.offset[n]), 0);
  g.adj_edge.assign(g.adj.size(), 0);
  std::vector<int> fill(g.offset.begin(), g.offset.end() - 1);
  for (size_t k = 0; k < e.size(); ++k) {
    const int a = e[k].a, b = e[k].b;
    g.adj[static_cast<size_t>(fill[static_cast<size_t>(a)])] = b;
    g.adj_edge[static_cast<size_t>(fill[static_cast<size_t>(a)]++)] = static_cast<int>(k);
    g.adj[static_cast<size_t>(fill[static_cast<size_t>(b)])] = a;
    g.adj_edge[static_cast<size_t>(fill[static_cast<size_t>(b)]++)] = static_cast<int>(k);
  }
}

}  // namespace

SampleGraph build_sample_graph(const SampleSet& samples, const SampleGraphOptions& options) {
  const int n = samples.size();
  if (options.k < 1) throw InputError("sample graph: k = " + std::to_string(options.k) + " must be at least 1");
  if (!samples.sdf.empty() && static_cast<int>(samples.sdf.size()) != n)
    throw InputError("sample graph: " + std::to_string(samples.sdf.size()) + " SDF values for " + std::to_string(n) +
                     " samples");
  SampleGraph g;
  g.num_nodes = n;
  if (n == 0) {
    g.offset.assign(1, 0);
    return g;
  }
  const bool has_sdf = !samples.sdf.empty();
  const int dim = has_sdf ? 4 : 3;
  std::vector<float> feat(static_cast<size_t>(n) * static_cast<size_t>(dim));
  std::vector<float> sdf4(has_sdf ? static_cast<size_t>(n) : 0);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) feat[static_cast<size_t>(i * dim + d)] = samples.P(i, d);
    if (has_sdf) {
      float s = samples.sdf[static_cast<size_t>(i)];
      if (!std::isfinite(s)) s = 0;
      sdf4[static_cast<size_t>(i)] = options.sdf_weight * s;
      feat[static_cast<size_t>(i * dim + 3)] = sdf4[static_cast<size_t>(i)];
    }
  }
  const KnnIndex index(feat.data(), n, dim);
  const int k = std::min(options.k, n - 1);
  if (k <= 0) {
    g.offset.assign(static_cast<size_t>(n) + 1, 0);
    return g;
  }
  const std::vector<int> nn = index.knn_self(k);
  auto row = [&](int i) { return nn.data() + static_cast<size_t>(i) * static_cast<size_t>(k); };
  auto contains = [&](int i, int j) {
    const int* r = row(i);
    return std::find(r, r + k, j) != r + k;
  };
  std::vector<int> degree(static_cast<size_t>(n), 0);
  for (int i = 0; i < n; ++i) {
    const int* r = row(i);
    for (int t = 0; t < k; ++t) {
      const int j = r[t];
      if (j < 0) continue;
      const bool mutual = contains(j, i);
      if (options.mutual && !mutual) continue;
      if (mutual && j < i) continue;  // mutual pairs are seen twice; keep one
      g.edges.push_back({std::min(i, j), std::max(i, j), 0, 0});
      ++degree[static_cast<size_t>(i)];
      ++degree[static_cast<size_t>(j)];
    }
  }
  if (options.mutual && options.min_degree > 0) {
    for (int i = 0; i < n; ++i) {
      const int* r = row(i);
      for (int t = 0; t < k && degree[static_cast<size_t>(i)] < options.min_degree; ++t) {
        const int j = r[t];
        if (j < 0 || contains(j, i)) continue;  // mutual ones are already edges
        g.edges.push_back({std::min(i, j), std::max(i, j), 0, 0});
        ++degree[static_cast<size_t>(i)];
        ++degree[static_cast<size_t>(j)];
      }
    }
  }
  finish_graph(g, &samples.P, has_sdf ? &sdf4 : nullptr, samples.N.rows() == n ? &samples.N : nullptr);
  return g;
}

MatX3f smooth_normals(const MatX3f& P, const MatX3f& N, int k) {
  const int n = static_cast<int>(P.rows());
  MatX3f out = N;
  if (n < 2 || k < 1 || N.rows() != n) return out;
  const KnnIndex index(P);
  k = std::min(k, n - 1);
  std::vector<float> d2;
  const std::vector<int> nn = index.knn_self(k, &d2);
  double mean = 0;
  for (float v : d2) mean += std::sqrt(std::max(0.0f, v));
  mean /= static_cast<double>(d2.size());
  const float inv = mean > 0 ? static_cast<float>(1.0 / (mean * mean)) : 0.0f;
  for (int i = 0; i < n; ++i) {
    Vec3 acc = N.row(i);
    for (int t = 0; t < k; ++t) {
      const size_t o = static_cast<size_t>(i) * static_cast<size_t>(k) + static_cast<size_t>(t);
      if (nn[o] < 0) continue;
      acc += std::exp(-d2[o] * inv) * N.row(nn[o]).transpose();
    }
    const float len = acc.norm();
    if (len > 1e-6f) out.row(i) = acc / len;
  }
  return out;
}

SampleGraph graph_from_edges(int num_nodes, const std::vector<std::pair<int, int>>& edges, const MatX3f* positions) {
  SampleGraph g;
  g.num_nodes = std::max(0, num_nodes);
  for (const auto& [a, b] : edges) {
    if (a == b || a < 0 || b < 0 || a >= g.num_nodes || b >= g.num_nodes) continue;
    g.edges.push_back({std::min(a, b), std::max(a, b), 0, 0});
  }
  finish_graph(g, positions, nullptr, nullptr);
  return g;
}

std::vector<int> label_components(const SampleGraph& graph, const std::vector<int>& labels, int* count) {
  const int n = graph.num_nodes;
  std::vector<int> comp(static_cast<size_t>(n), -1);
  std::vector<int> stack;
  int c = 0;
  for (int s = 0; s < n; ++s) {
    if (comp[static_cast<size_t>(s)] >= 0) continue;
    comp[static_cast<size_t>(s)] = c;
    stack.assign(1, s);
    while (!stack.empty()) {
      const int u = stack.back();
      stack.pop_back();
      for (int e = graph.offset[static_cast<size_t>(u)]; e < graph.offset[static_cast<size_t>(u) + 1]; ++e) {
        const int v = graph.adj[static_cast<size_t>(e)];
        if (comp[static_cast<size_t>(v)] < 0 && labels[static_cast<size_t>(v)] == labels[static_cast<size_t>(u)]) {
          comp[static_cast<size_t>(v)] = c;
          stack.push_back(v);
        }
      }
    }
    ++c;
  }
  if (count) *count = c;
  return comp;
}

int compact_labels(std::vector<int>& labels) {
  std::unordered_map<int, int> map;
  int next = 0;
  for (int& l : labels) {
    auto [it, fresh] = map.try_emplace(l, next);
    if (fresh) ++next;
    l = it->second;
  }
  return next;
}

}  // namespace inspire
