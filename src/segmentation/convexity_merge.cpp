#include "segmentation/convexity_merge.h"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <map>
#include <limits>
#include <numeric>
#include <queue>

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
double concavity_of(const MatX3f& P, const std::vector<int>& pts, const MatX3f* N = nullptr,
                    const std::vector<int>* hull_points = nullptr, std::vector<int>* hull_vertices = nullptr) {
  const ConvexHull h = convex_hull(P, hull_points ? *hull_points : pts);
  if (hull_vertices) *hull_vertices = h.valid ? h.vertices : (hull_points ? *hull_points : pts);
  return h.mean_depth(P, N, pts);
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

namespace {

// Dijkstra over the local graph restricted to nodes with cluster id `c`.
void dijkstra(const SampleGraph& g, const std::vector<int>& cl, int c, int src, std::vector<float>& dist,
              std::vector<int>* parent) {
  using Item = std::pair<float, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> pq;
  dist[static_cast<size_t>(src)] = 0;
  if (parent) (*parent)[static_cast<size_t>(src)] = -1;
  pq.push({0.0f, src});
  while (!pq.empty()) {
    const auto [d, u] = pq.top();
    pq.pop();
    if (d > dist[static_cast<size_t>(u)]) continue;
    for (int e = g.offset[static_cast<size_t>(u)]; e < g.offset[static_cast<size_t>(u) + 1]; ++e) {
      const int v = g.adj[static_cast<size_t>(e)];
      if (cl[static_cast<size_t>(v)] != c) continue;
      const float nd = d + g.edges[static_cast<size_t>(g.adj_edge[static_cast<size_t>(e)])].spatial_dist;
      if (nd < dist[static_cast<size_t>(v)]) {
        dist[static_cast<size_t>(v)] = nd;
        if (parent) (*parent)[static_cast<size_t>(v)] = u;
        pq.push({nd, v});
      }
    }
  }
}

}  // namespace

std::vector<int> split_branches(const SampleGraph& g, const std::vector<int>& clusters_in, float min_persistence,
                                int min_samples) {
  std::vector<int> cl = clusters_in;
  const int L = compact_labels(cl);
  const int n = g.num_nodes;
  std::vector<std::vector<int>> members(static_cast<size_t>(L));
  for (int i = 0; i < n; ++i) members[static_cast<size_t>(cl[static_cast<size_t>(i)])].push_back(i);
  std::vector<int> out = cl;
  int next_label = L;
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<float> dist(static_cast<size_t>(n), inf);
  std::vector<int> parent(static_cast<size_t>(n), -1);
  std::vector<int> uf(static_cast<size_t>(n), -1);
  std::vector<float> birth(static_cast<size_t>(n), 0);
  std::vector<std::vector<int>> comp_members(static_cast<size_t>(n));
  auto find = [&](int x) {
    while (uf[static_cast<size_t>(x)] != x) x = uf[static_cast<size_t>(x)] = uf[static_cast<size_t>(uf[static_cast<size_t>(x)])];
    return x;
  };
  for (int c = 0; c < L; ++c) {
    const auto& mem = members[static_cast<size_t>(c)];
    if (static_cast<int>(mem.size()) < 2 * min_samples) continue;
    auto reset = [&]() {
      for (int i : mem) dist[static_cast<size_t>(i)] = inf;
    };
    auto farthest = [&]() {
      int best = mem[0];
      for (int i : mem)
        if (dist[static_cast<size_t>(i)] < inf && dist[static_cast<size_t>(i)] > dist[static_cast<size_t>(best)]) best = i;
      return best;
    };
    // Double sweep for the diameter, then its midpoint as the geodesic centre.
    reset();
    dijkstra(g, cl, c, mem[0], dist, nullptr);
    const int a = farthest();
    reset();
    dijkstra(g, cl, c, a, dist, &parent);
    const int b = farthest();
    const float half = 0.5f * dist[static_cast<size_t>(b)];
    int centre = b;
    while (parent[static_cast<size_t>(centre)] >= 0 && dist[static_cast<size_t>(centre)] > half) centre = parent[static_cast<size_t>(centre)];
    reset();
    dijkstra(g, cl, c, centre, dist, nullptr);
    // Split tree of superlevel sets of dist (samples unreachable from the centre are skipped).
    std::vector<int> order;
    for (int i : mem)
      if (dist[static_cast<size_t>(i)] < inf) order.push_back(i);
    std::sort(order.begin(), order.end(), [&](int x, int y) {
      return dist[static_cast<size_t>(x)] > dist[static_cast<size_t>(y)] || (dist[static_cast<size_t>(x)] == dist[static_cast<size_t>(y)] && x < y);
    });
    for (int i : mem) {
      uf[static_cast<size_t>(i)] = -1;
      comp_members[static_cast<size_t>(i)].clear();
    }
    for (int v : order) {
      uf[static_cast<size_t>(v)] = v;
      birth[static_cast<size_t>(v)] = dist[static_cast<size_t>(v)];
      comp_members[static_cast<size_t>(v)].assign(1, v);
      for (int e = g.offset[static_cast<size_t>(v)]; e < g.offset[static_cast<size_t>(v) + 1]; ++e) {
        const int u = g.adj[static_cast<size_t>(e)];
        if (cl[static_cast<size_t>(u)] != c || uf[static_cast<size_t>(u)] < 0) continue;
        int ru = find(u), rv = find(v);
        if (ru == rv) continue;
        // Elder rule: the component born lower (shorter branch) dies here.
        if (birth[static_cast<size_t>(ru)] < birth[static_cast<size_t>(rv)]) std::swap(ru, rv);
        // ru survives; rv dies unless rv is just v's fresh singleton.
        const bool fresh = rv == v && comp_members[static_cast<size_t>(rv)].size() == 1;
        if (!fresh) {
          const float persistence = birth[static_cast<size_t>(rv)] - dist[static_cast<size_t>(v)];
          auto& dying = comp_members[static_cast<size_t>(rv)];
          if (persistence >= min_persistence && static_cast<int>(dying.size()) >= min_samples) {
            // A branch: its samples that still carry the cluster's label get a new one.
            const int lab = next_label++;
            for (int i : dying)
              if (out[static_cast<size_t>(i)] == c) out[static_cast<size_t>(i)] = lab;
          }
        }
        uf[static_cast<size_t>(rv)] = ru;
        auto& dst = comp_members[static_cast<size_t>(ru)];
        auto& src = comp_members[static_cast<size_t>(rv)];
        dst.insert(dst.end(), src.begin(), src.end());
        src.clear();
      }
    }
  }
  compact_labels(out);
  return out;
}

ConvexityMergeResult convexity_merge(const SampleSet& samples, const SampleGraph& local, const std::vector<int>& clusters,
                                     const ConvexityMergeOptions& o, const RayScene* scene) {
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
  // Per cluster: its even subsample, and the vertices of that subsample's hull (the hull of a
  // union of subsamples is the hull of the union of their hull vertices: a few dozen points).
  std::vector<std::vector<int>> sub(static_cast<size_t>(L)), hull_vertices(static_cast<size_t>(L));
  auto refresh = [&](int c) {
    sub[static_cast<size_t>(c)] = subsample(members[static_cast<size_t>(c)], o.max_hull_points);
    conc[static_cast<size_t>(c)] = concavity_of(P, sub[static_cast<size_t>(c)], N, nullptr, &hull_vertices[static_cast<size_t>(c)]);
  };
  for (int c = 0; c < L; ++c) {
    refresh(c);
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
  // Chord test (Kaick et al. 2014's line of sight, on the surface samples): the chord p-q lies
  // inside the solid when it leaves p and enters q against their outward normals and crosses no
  // face in between.
  const bool can_chord = scene != nullptr && o.visibility_weight > 0 && samples.N.rows() == n &&
                         static_cast<int>(samples.face.size()) == n;
  auto chord_outside = [&](int p, int q) {
    const Vec3 a = P.row(p), b = P.row(q);
    const Vec3 d = b - a;
    const float len = d.norm();
    if (len < 1e-6f) return false;
    const Vec3 u = d / len;
    if (u.dot(samples.N.row(p).transpose()) > -0.05f || u.dot(samples.N.row(q).transpose()) < 0.05f) return true;
    Ray ray;
    ray.origin = a;
    ray.dir = u;
    ray.tnear = 1e-4f;
    ray.tfar = len * (1.0f - 1e-3f) - 1e-4f;
    ray.ignore_face = samples.face[static_cast<size_t>(p)];
    return ray.tfar > ray.tnear && scene->occluded(ray);
  };
  auto outside_share = [&](const std::vector<int>& X, const std::vector<int>& Y, int trials, std::uint64_t seed) {
    if (X.empty() || Y.empty() || trials <= 0) return 0.0;
    std::uint64_t st = seed * 6364136223846793005ull + 1442695040888963407ull;
    auto next = [&]() {
      st = st * 6364136223846793005ull + 1442695040888963407ull;
      return static_cast<size_t>(st >> 33);
    };
    int out = 0, cnt = 0;
    for (int t = 0; t < trials; ++t) {
      const int p = X[next() % X.size()], q = Y[next() % Y.size()];
      if (p == q) continue;
      ++cnt;
      out += chord_outside(p, q);
    }
    return cnt ? static_cast<double>(out) / cnt : 0.0;
  };
  // Concavity gained by a union over the size-weighted mean of its parts (what it would be if
  // joining added no concavity).
  auto wmean = [](double ca, size_t na, double cb, size_t nb) {
    return (ca * static_cast<double>(na) + cb * static_cast<double>(nb)) / static_cast<double>(std::max<size_t>(1, na + nb));
  };
  std::vector<int> stamp(static_cast<size_t>(n), -1);
  int stamp_id = 0;
  // Every term is >= 0, so a partial sum at or above the threshold settles "no merge" (exactly:
  // a pair's cost only changes when one of its clusters does, and then it is recomputed).
  // Terms go cheapest first.
  auto pair_cost = [&](int a, int b, const std::vector<CrossEdge>& edges) {
    const auto& ma = members[static_cast<size_t>(a)];
    const auto& mb = members[static_cast<size_t>(b)];
    double acc = 0;
    double sdf_term = 0, crease = 0, global = 0, gvis = 0, junction = 0, vis = 0;
    if (has_sdf && o.sdf_weight > 0) {
      const double sa = sdf_sum[static_cast<size_t>(a)] / static_cast<double>(ma.size());
      const double sb = sdf_sum[static_cast<size_t>(b)] / static_cast<double>(mb.size());
      sdf_term = std::abs(std::log((sa + 1e-3) / (sb + 1e-3)));
      acc += o.sdf_weight * sdf_term;
    }
    if (o.crease_weight > 0) {
      int creased = 0;
      for (const auto& e : edges) creased += e.bend > o.crease_bend;
      crease = static_cast<double>(creased) / static_cast<double>(edges.size());
      acc += o.crease_weight * crease;
    }
    if (acc >= o.threshold) return acc;
    if (o.global_weight > 0) {
      std::vector<int> u = sub[static_cast<size_t>(a)];
      u.insert(u.end(), sub[static_cast<size_t>(b)].begin(), sub[static_cast<size_t>(b)].end());
      std::vector<int> hv = hull_vertices[static_cast<size_t>(a)];
      hv.insert(hv.end(), hull_vertices[static_cast<size_t>(b)].begin(), hull_vertices[static_cast<size_t>(b)].end());
      global = concavity_of(P, u, N, &hv) -
               (o.use_max ? std::max(conc[static_cast<size_t>(a)], conc[static_cast<size_t>(b)])
                          : wmean(conc[static_cast<size_t>(a)], ma.size(), conc[static_cast<size_t>(b)], mb.size()));
      acc += o.global_weight * std::max(0.0, global);
    }
    if (acc >= o.threshold) return acc;
    const std::uint64_t seed = (static_cast<std::uint64_t>(a) << 32) ^ static_cast<std::uint64_t>(b) ^ (ma.size() << 16) ^ mb.size();
    if (can_chord && o.global_visibility_weight > 0) {
      const double gb = outside_share(ma, mb, o.chords, seed + 3);
      const double gw = 0.5 * (outside_share(ma, ma, o.chords / 2, seed + 4) + outside_share(mb, mb, o.chords / 2, seed + 5));
      gvis = gb - gw;
      acc += o.global_visibility_weight * std::max(0.0, gvis);
    }
    if (acc >= o.threshold) return acc;
    // Junction: samples of A u B within junction_radius of the common boundary.
    std::vector<int> bnd;
    bnd.reserve(2 * edges.size());
    for (const auto& e : edges) {
      bnd.push_back(e.a);
      bnd.push_back(e.b);
    }
    std::sort(bnd.begin(), bnd.end());
    bnd.erase(std::unique(bnd.begin(), bnd.end()), bnd.end());
    bnd = subsample(bnd, 48);
    ++stamp_id;
    std::vector<int> ja, jb;
    for (int smp : bnd) {
      for (const KnnHit& h : index.radius(P.row(smp).data(), o.junction_radius, false)) {
        const int c = owner[static_cast<size_t>(h.index)];
        if ((c != a && c != b) || stamp[static_cast<size_t>(h.index)] == stamp_id) continue;
        stamp[static_cast<size_t>(h.index)] = stamp_id;
        (c == a ? ja : jb).push_back(h.index);
      }
    }
    std::sort(ja.begin(), ja.end());  // deterministic subsampling whatever the tree's visit order
    std::sort(jb.begin(), jb.end());
    if (o.junction_weight > 0) {
      std::vector<int> ju = ja;
      ju.insert(ju.end(), jb.begin(), jb.end());
      const double ca = cluster_concavity(P, ja, o.max_hull_points, N), cb = cluster_concavity(P, jb, o.max_hull_points, N);
      junction = cluster_concavity(P, ju, o.max_hull_points, N) - (o.use_max ? std::max(ca, cb) : wmean(ca, ja.size(), cb, jb.size()));
      acc += o.junction_weight * std::max(0.0, junction);
    }
    if (acc >= o.threshold) return acc;
    if (can_chord) {
      const double between = outside_share(ja, jb, o.chords, seed);
      const double within = 0.5 * (outside_share(ja, ja, o.chords / 2, seed + 1) + outside_share(jb, jb, o.chords / 2, seed + 2));
      vis = between - within;
      acc += o.visibility_weight * std::max(0.0, vis);
    }
    return acc;
  };
  std::map<std::pair<int, int>, double> cost;
  for (const auto& [key, edges] : cross)
    if (static_cast<int>(edges.size()) >= o.min_shared_edges) cost[key] = pair_cost(key.first, key.second, edges);

  int live = L;
  while (!cost.empty() && live > std::max(1, o.min_clusters)) {
    const auto best = std::min_element(cost.begin(), cost.end(), [](const auto& x, const auto& y) { return x.second < y.second; });
    if (best->second >= o.threshold) break;
    const int a = best->first.first, b = best->first.second;  // merge b into a (a < b)
    ++r.merges;
    --live;
    for (int i : members[static_cast<size_t>(b)]) owner[static_cast<size_t>(i)] = a;
    members[static_cast<size_t>(a)].insert(members[static_cast<size_t>(a)].end(), members[static_cast<size_t>(b)].begin(),
                                           members[static_cast<size_t>(b)].end());
    members[static_cast<size_t>(b)].clear();
    sdf_sum[static_cast<size_t>(a)] += sdf_sum[static_cast<size_t>(b)];
    refresh(a);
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
