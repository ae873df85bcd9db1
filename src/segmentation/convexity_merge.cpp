#include "segmentation/convexity_merge.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <map>
#include <numeric>

#include "geometry/knn.h"
#include "segmentation/convex_hull.h"

namespace inspire {

namespace {

std::vector<int> subsample(const std::vector<int>& members, int max_points) {
  if (max_points <= 0 || static_cast<int>(members.size()) <= max_points) return members;
  std::vector<int> out;
  out.reserve(static_cast<size_t>(max_points));
  const double step = static_cast<double>(members.size()) / max_points;
  for (int i = 0; i < max_points; ++i) out.push_back(members[static_cast<size_t>(i * step)]);
  return out;
}

// Normals for facing-aware depth (set per call site; null: plain depth).
double concavity_of(const MatX3f& P, const std::vector<int>& pts, const MatX3f* N = nullptr) {
  const ConvexHull h = convex_hull(P, pts);
  if (!h.valid) return 0.0;
  double sum = 0;
  for (int i : pts)
    sum += N ? h.facing_depth(P.row(i).transpose(), N->row(i).transpose()) : std::max(0.0, h.depth(P.row(i).transpose()));
  return sum / static_cast<double>(pts.size());
}

struct CrossEdge {
  int a, b;  // samples
  float bend;
};

}  // namespace

double cluster_concavity(const MatX3f& P, const std::vector<int>& subset, int max_points, const MatX3f* normals) {
  return concavity_of(P, subsample(subset, max_points), normals);
}

int absorb_small_clusters(const SampleGraph& graph, std::vector<int>& labels, int min_samples) {
  int L = compact_labels(labels);
  if (min_samples <= 1 || L <= 1) return L;
  for (;;) {
    std::vector<int> size(static_cast<size_t>(L), 0);
    for (int l : labels) ++size[static_cast<size_t>(l)];
    std::vector<std::map<int, int>> links(static_cast<size_t>(L));
    for (const auto& e : graph.edges) {
      const int a = labels[static_cast<size_t>(e.a)], b = labels[static_cast<size_t>(e.b)];
      if (a == b) continue;
      ++links[static_cast<size_t>(a)][b];
      ++links[static_cast<size_t>(b)][a];
    }
    std::vector<int> order(static_cast<size_t>(L));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) {
      return size[static_cast<size_t>(a)] < size[static_cast<size_t>(b)] ||
             (size[static_cast<size_t>(a)] == size[static_cast<size_t>(b)] && a < b);
    });
    std::vector<int> target(static_cast<size_t>(L));
    std::iota(target.begin(), target.end(), 0);
    std::vector<char> touched(static_cast<size_t>(L), 0);
    bool any = false;
    for (int c : order) {
      if (size[static_cast<size_t>(c)] >= min_samples) break;
      if (touched[static_cast<size_t>(c)] || links[static_cast<size_t>(c)].empty()) continue;
      int best = -1, best_n = -1;
      for (const auto& [d, cnt] : links[static_cast<size_t>(c)])
        if (cnt > best_n || (cnt == best_n && size[static_cast<size_t>(d)] > size[static_cast<size_t>(best)])) {
          best = d;
          best_n = cnt;
        }
      if (touched[static_cast<size_t>(best)]) continue;  // settle chains in the next round
      target[static_cast<size_t>(c)] = best;
      touched[static_cast<size_t>(c)] = touched[static_cast<size_t>(best)] = 1;
      any = true;
    }
    if (!any) break;
    for (int& l : labels) l = target[static_cast<size_t>(l)];
    L = compact_labels(labels);
  }
  return L;
}

std::vector<int> split_at_creases(const SampleGraph& local, const std::vector<int>& clusters, float max_bend, int min_samples) {
  std::vector<std::pair<int, int>> keep;
  keep.reserve(local.edges.size());
  for (const auto& e : local.edges)
    if (e.bend <= max_bend && clusters[static_cast<size_t>(e.a)] == clusters[static_cast<size_t>(e.b)]) keep.push_back({e.a, e.b});
  const SampleGraph cut = graph_from_edges(local.num_nodes, keep);
  std::vector<int> out = label_components(cut, std::vector<int>(static_cast<size_t>(local.num_nodes), 0));
  absorb_small_clusters(local, out, min_samples);
  return out;
}

ConvexityMergeResult convexity_merge(const SampleSet& samples, const SampleGraph& local, const std::vector<int>& clusters,
                                     const ConvexityMergeOptions& o) {
  ConvexityMergeResult r;
  r.cluster = clusters;
  const int n = local.num_nodes;
  if (n == 0) return r;
  int L = absorb_small_clusters(local, r.cluster, o.min_cluster_samples);
  const MatX3f& P = samples.P;
  const bool has_sdf = static_cast<int>(samples.sdf.size()) == n;
  const MatX3f* N = (o.facing && samples.N.rows() == n) ? &samples.N : nullptr;

  std::vector<std::vector<int>> members(static_cast<size_t>(L));
  for (int i = 0; i < n; ++i) members[static_cast<size_t>(r.cluster[static_cast<size_t>(i)])].push_back(i);
  std::vector<double> conc(static_cast<size_t>(L)), sdf_sum(static_cast<size_t>(L), 0.0);
  for (int c = 0; c < L; ++c) {
    conc[static_cast<size_t>(c)] = cluster_concavity(P, members[static_cast<size_t>(c)], o.max_hull_points, N);
    if (has_sdf)
      for (int i : members[static_cast<size_t>(c)]) sdf_sum[static_cast<size_t>(c)] += samples.sdf[static_cast<size_t>(i)];
  }
  // Edges of the local graph between clusters.
  std::map<std::pair<int, int>, std::vector<CrossEdge>> cross;
  for (const auto& e : local.edges) {
    int a = r.cluster[static_cast<size_t>(e.a)], b = r.cluster[static_cast<size_t>(e.b)];
    if (a == b) continue;
    if (a > b) std::swap(a, b);
    cross[{a, b}].push_back({e.a, e.b, e.bend});
  }
  const KnnIndex index(P);
  std::vector<int> owner = r.cluster;  // current cluster of each sample
  auto pair_cost = [&](int a, int b, const std::vector<CrossEdge>& edges) {
    // Crease share.
    int creased = 0;
    for (const auto& e : edges) creased += e.bend > o.crease_bend;
    const double crease = static_cast<double>(creased) / static_cast<double>(edges.size());
    // Junction: samples of A u B near the boundary.
    std::vector<int> bnd;
    for (const auto& e : edges) {
      bnd.push_back(e.a);
      bnd.push_back(e.b);
    }
    std::sort(bnd.begin(), bnd.end());
    bnd.erase(std::unique(bnd.begin(), bnd.end()), bnd.end());
    bnd = subsample(bnd, 48);
    std::vector<char> mark(static_cast<size_t>(n), 0);
    std::vector<int> ja, jb;
    for (int s : bnd) {
      for (const KnnHit& h : index.radius(P.row(s).data(), o.junction_radius)) {
        const int c = owner[static_cast<size_t>(h.index)];
        if ((c != a && c != b) || mark[static_cast<size_t>(h.index)]) continue;
        mark[static_cast<size_t>(h.index)] = 1;
        (c == a ? ja : jb).push_back(h.index);
      }
    }
    std::vector<int> ju = ja;
    ju.insert(ju.end(), jb.begin(), jb.end());
    // Concavity gained by the union over the size-weighted mean of its parts (what it would be
    // if joining added no concavity).
    auto wmean = [](double ca, size_t na, double cb, size_t nb) {
      return (ca * static_cast<double>(na) + cb * static_cast<double>(nb)) / static_cast<double>(std::max<size_t>(1, na + nb));
    };
    const double junction = cluster_concavity(P, ju, o.max_hull_points, N) -
                            (o.use_max ? std::max(cluster_concavity(P, ja, o.max_hull_points, N), cluster_concavity(P, jb, o.max_hull_points, N))
                                       : wmean(cluster_concavity(P, ja, o.max_hull_points, N), ja.size(),
                                               cluster_concavity(P, jb, o.max_hull_points, N), jb.size()));
    // Global concavity gain.
    std::vector<int> u = subsample(members[static_cast<size_t>(a)], o.max_hull_points);
    const std::vector<int> ub = subsample(members[static_cast<size_t>(b)], o.max_hull_points);
    u.insert(u.end(), ub.begin(), ub.end());
    const double global = concavity_of(P, subsample(u, o.max_hull_points), N) -
                          (o.use_max ? std::max(conc[static_cast<size_t>(a)], conc[static_cast<size_t>(b)])
                                     : wmean(conc[static_cast<size_t>(a)], members[static_cast<size_t>(a)].size(),
                                             conc[static_cast<size_t>(b)], members[static_cast<size_t>(b)].size()));
    double sdf_term = 0;
    if (has_sdf) {
      const double ma = sdf_sum[static_cast<size_t>(a)] / static_cast<double>(members[static_cast<size_t>(a)].size());
      const double mb = sdf_sum[static_cast<size_t>(b)] / static_cast<double>(members[static_cast<size_t>(b)].size());
      sdf_term = std::abs(std::log((ma + 1e-3) / (mb + 1e-3)));
    }
    if (std::getenv("SEG_DEBUG"))
      std::fprintf(stderr, "pair %d(%zu) %d(%zu) edges %zu crease %.2f junction %.5f global %.5f sdf %.2f -> %.2f\n", a,
                   members[static_cast<size_t>(a)].size(), b, members[static_cast<size_t>(b)].size(), edges.size(), crease, junction,
                   global, sdf_term,
                   o.junction_weight * std::max(0.0, junction) + o.crease_weight * crease + o.global_weight * std::max(0.0, global) +
                       o.sdf_weight * sdf_term);
    return o.junction_weight * std::max(0.0, junction) + o.crease_weight * crease + o.global_weight * std::max(0.0, global) +
           o.sdf_weight * sdf_term;
  };
  std::map<std::pair<int, int>, double> cost;
  for (const auto& [key, edges] : cross)
    if (static_cast<int>(edges.size()) >= o.min_shared_edges) cost[key] = pair_cost(key.first, key.second, edges);

  while (!cost.empty()) {
    const auto best = std::min_element(cost.begin(), cost.end(), [](const auto& x, const auto& y) { return x.second < y.second; });
    if (best->second >= o.threshold) break;
    if (std::getenv("SEG_DEBUG")) std::fprintf(stderr, "MERGE %d %d cost %.2f\n", best->first.first, best->first.second, best->second);
    const int a = best->first.first, b = best->first.second;  // merge b into a (a < b)
    ++r.merges;
    for (int i : members[static_cast<size_t>(b)]) owner[static_cast<size_t>(i)] = a;
    members[static_cast<size_t>(a)].insert(members[static_cast<size_t>(a)].end(), members[static_cast<size_t>(b)].begin(),
                                           members[static_cast<size_t>(b)].end());
    members[static_cast<size_t>(b)].clear();
    sdf_sum[static_cast<size_t>(a)] += sdf_sum[static_cast<size_t>(b)];
    conc[static_cast<size_t>(a)] = cluster_concavity(P, members[static_cast<size_t>(a)], o.max_hull_points, N);
    std::map<std::pair<int, int>, std::vector<CrossEdge>> next;
    for (auto& [key, edges] : cross) {
      int x = key.first == b ? a : key.first, y = key.second == b ? a : key.second;
      if (x == y) continue;
      if (x > y) std::swap(x, y);
      auto& dst = next[{x, y}];
      dst.insert(dst.end(), edges.begin(), edges.end());
    }
    cross.swap(next);
    for (auto it = cost.begin(); it != cost.end();) {
      const auto& k = it->first;
      if (k.first == a || k.second == a || k.first == b || k.second == b)
        it = cost.erase(it);
      else
        ++it;
    }
    for (const auto& [key, edges] : cross)
      if ((key.first == a || key.second == a) && static_cast<int>(edges.size()) >= o.min_shared_edges)
        cost[key] = pair_cost(key.first, key.second, edges);
  }
  r.cluster = owner;
  r.num_clusters = compact_labels(r.cluster);
  return r;
}

}  // namespace inspire
