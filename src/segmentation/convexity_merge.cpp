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

namespace {

// The greedy merge's state over the current clusters: members, hull subsamples, concavities,
// SDF sums and each sample's owner; the pair cost and its terms (cheapest first); one merge.
// Every cost term is >= 0, so a partial sum at or above the threshold settles "no merge"
// (exactly: a pair's cost only changes when one of its clusters does, and then it is recomputed).
class ClusterMerger {
 public:
  // `cluster`: n cluster ids in 0..L-1 (after the small clusters were absorbed).
  ClusterMerger(const SampleSet& samples, int n, const std::vector<int>& cluster, int L, const ConvexityMergeOptions& o,
                const RayScene* scene)
      : o_(o), samples_(samples), P_(samples.P), n_(n),
        has_sdf_(static_cast<int>(samples.sdf.size()) == n_),
        N_((o.facing && samples.N.rows() == n_) ? &samples.N : nullptr),
        // Chord test (Kaick et al. 2014's line of sight, on the surface samples).
        can_chord_(scene != nullptr && o.visibility_weight > 0 && samples.N.rows() == n_ &&
                   static_cast<int>(samples.face.size()) == n_),
        scene_(scene), index_(samples.P), owner_(cluster), stamp_(static_cast<size_t>(n_), -1),
        members_(static_cast<size_t>(L)), sub_(static_cast<size_t>(L)), hull_vertices_(static_cast<size_t>(L)),
        conc_(static_cast<size_t>(L)), sdf_sum_(static_cast<size_t>(L), 0.0) {
    for (int i = 0; i < n_; ++i) members_[static_cast<size_t>(owner_[static_cast<size_t>(i)])].push_back(i);
    for (int c = 0; c < L; ++c) {
      refresh(c);
      if (has_sdf_)
        for (int i : members_[static_cast<size_t>(c)]) sdf_sum_[static_cast<size_t>(c)] += samples.sdf[static_cast<size_t>(i)];
    }
  }

  // The cost of joining clusters a and b, adjacent over `edges`; >= o.threshold means "no".
  double pair_cost(int a, int b, const std::vector<CrossEdge>& edges) {
    double acc = sdf_cost(a, b);
    if (acc >= o_.threshold) return acc;
    if (o_.global_weight > 0) acc += o_.global_weight * std::max(0.0, global_concavity_gain(a, b));
    if (acc >= o_.threshold) return acc;
    const auto& ma = members_[static_cast<size_t>(a)];
    const auto& mb = members_[static_cast<size_t>(b)];
    const std::uint64_t seed = (static_cast<std::uint64_t>(a) << 32) ^ static_cast<std::uint64_t>(b) ^ (ma.size() << 16) ^ mb.size();
    if (can_chord_ && o_.global_visibility_weight > 0) acc += o_.global_visibility_weight * std::max(0.0, visibility_loss(ma, mb, seed + 3));
    if (acc >= o_.threshold) return acc;
    std::vector<int> ja, jb;
    junction_samples(a, b, edges, ja, jb);
    if (o_.junction_weight > 0) {
      std::vector<int> ju = ja;
      ju.insert(ju.end(), jb.begin(), jb.end());
      const double ca = cluster_concavity(P_, ja, o_.max_hull_points, N_), cb = cluster_concavity(P_, jb, o_.max_hull_points, N_);
      const double junction =
          cluster_concavity(P_, ju, o_.max_hull_points, N_) - (o_.use_max ? std::max(ca, cb) : wmean(ca, ja.size(), cb, jb.size()));
      acc += o_.junction_weight * std::max(0.0, junction);
    }
    if (acc >= o_.threshold) return acc;
    if (can_chord_) acc += o_.visibility_weight * std::max(0.0, visibility_loss(ja, jb, seed));
    return acc;
  }

  // Cluster b joins cluster a.
  void merge(int a, int b) {
    for (int i : members_[static_cast<size_t>(b)]) owner_[static_cast<size_t>(i)] = a;
    auto& ma = members_[static_cast<size_t>(a)];
    ma.insert(ma.end(), members_[static_cast<size_t>(b)].begin(), members_[static_cast<size_t>(b)].end());
    members_[static_cast<size_t>(b)].clear();
    sdf_sum_[static_cast<size_t>(a)] += sdf_sum_[static_cast<size_t>(b)];
    refresh(a);
  }

  const std::vector<int>& owner() const { return owner_; }

 private:
  // A cluster's even subsample and the vertices of that subsample's hull (the hull of a union of
  // subsamples is the hull of the union of their hull vertices: a few dozen points).
  void refresh(int c) {
    sub_[static_cast<size_t>(c)] = subsample(members_[static_cast<size_t>(c)], o_.max_hull_points);
    conc_[static_cast<size_t>(c)] = concavity_of(P_, sub_[static_cast<size_t>(c)], N_, nullptr, &hull_vertices_[static_cast<size_t>(c)]);
  }

  // Concavity gained by a union over the size-weighted mean of its parts (what it would be if
  // joining added no concavity).
  static double wmean(double ca, size_t na, double cb, size_t nb) {
    return (ca * static_cast<double>(na) + cb * static_cast<double>(nb)) / static_cast<double>(std::max<size_t>(1, na + nb));
  }

  // The SDF ratio term, weighted (no geometry queries).
  double sdf_cost(int a, int b) const {
    if (!has_sdf_ || o_.sdf_weight <= 0) return 0;
    const double sa = sdf_sum_[static_cast<size_t>(a)] / static_cast<double>(members_[static_cast<size_t>(a)].size());
    const double sb = sdf_sum_[static_cast<size_t>(b)] / static_cast<double>(members_[static_cast<size_t>(b)].size());
    return o_.sdf_weight * std::abs(std::log((sa + 1e-3) / (sb + 1e-3)));
  }

  // Concavity of the union's hull over that of its parts (max or size-weighted mean).
  double global_concavity_gain(int a, int b) const {
    std::vector<int> u = sub_[static_cast<size_t>(a)];
    u.insert(u.end(), sub_[static_cast<size_t>(b)].begin(), sub_[static_cast<size_t>(b)].end());
    std::vector<int> hv = hull_vertices_[static_cast<size_t>(a)];
    hv.insert(hv.end(), hull_vertices_[static_cast<size_t>(b)].begin(), hull_vertices_[static_cast<size_t>(b)].end());
    const size_t na = members_[static_cast<size_t>(a)].size(), nb = members_[static_cast<size_t>(b)].size();
    return concavity_of(P_, u, N_, &hv) - (o_.use_max ? std::max(conc_[static_cast<size_t>(a)], conc_[static_cast<size_t>(b)])
                                                       : wmean(conc_[static_cast<size_t>(a)], na, conc_[static_cast<size_t>(b)], nb));
  }

  // Chords between X and Y that leave the solid, minus those within each (seeds: seed, +1, +2).
  double visibility_loss(const std::vector<int>& X, const std::vector<int>& Y, std::uint64_t seed) const {
    const double between = outside_share(X, Y, o_.chords, seed);
    const double within = 0.5 * (outside_share(X, X, o_.chords / 2, seed + 1) + outside_share(Y, Y, o_.chords / 2, seed + 2));
    return between - within;
  }

  // The chord p-q lies inside the solid when it leaves p and enters q against their outward
  // normals and crosses no face in between.
  bool chord_outside(int p, int q) const {
    const Vec3 a = P_.row(p), b = P_.row(q);
    const Vec3 d = b - a;
    const float len = d.norm();
    if (len < 1e-6f) return false;
    const Vec3 u = d / len;
    if (u.dot(samples_.N.row(p).transpose()) > -0.05f || u.dot(samples_.N.row(q).transpose()) < 0.05f) return true;
    Ray ray;
    ray.origin = a;
    ray.dir = u;
    ray.tnear = 1e-4f;
    ray.tfar = len * (1.0f - 1e-3f) - 1e-4f;
    ray.ignore_face = samples_.face[static_cast<size_t>(p)];
    return ray.tfar > ray.tnear && scene_->occluded(ray);
  }

  // Share of `trials` random chords from X to Y that leave the solid (a seeded LCG).
  double outside_share(const std::vector<int>& X, const std::vector<int>& Y, int trials, std::uint64_t seed) const {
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
  }

  // Samples of a and b within junction_radius of their common boundary (sorted).
  void junction_samples(int a, int b, const std::vector<CrossEdge>& edges, std::vector<int>& ja, std::vector<int>& jb) {
    std::vector<int> bnd;
    bnd.reserve(2 * edges.size());
    for (const auto& e : edges) {
      bnd.push_back(e.a);
      bnd.push_back(e.b);
    }
    std::sort(bnd.begin(), bnd.end());
    bnd.erase(std::unique(bnd.begin(), bnd.end()), bnd.end());
    bnd = subsample(bnd, 48);
    ++stamp_id_;
    for (int smp : bnd) {
      for (const KnnHit& h : index_.radius(P_.row(smp).data(), o_.junction_radius, false)) {
        const int c = owner_[static_cast<size_t>(h.index)];
        if ((c != a && c != b) || stamp_[static_cast<size_t>(h.index)] == stamp_id_) continue;
        stamp_[static_cast<size_t>(h.index)] = stamp_id_;
        (c == a ? ja : jb).push_back(h.index);
      }
    }
    std::sort(ja.begin(), ja.end());  // deterministic subsampling whatever the tree's visit order
    std::sort(jb.begin(), jb.end());
  }

  const ConvexityMergeOptions& o_;
  const SampleSet& samples_;
  const MatX3f& P_;
  const int n_;
  const bool has_sdf_;
  const MatX3f* N_;
  const bool can_chord_;
  const RayScene* scene_;
  const KnnIndex index_;
  std::vector<int> owner_;  // current cluster of each sample
  std::vector<int> stamp_;
  int stamp_id_ = 0;
  std::vector<std::vector<int>> members_, sub_, hull_vertices_;
  std::vector<double> conc_, sdf_sum_;
};

using CrossEdges = std::map<std::pair<int, int>, std::vector<CrossEdge>>;

// The local graph's edges between different clusters, by cluster pair (a < b).
CrossEdges cross_edges(const SampleGraph& local, const std::vector<int>& cluster) {
  CrossEdges cross;
  for (const auto& e : local.edges) {
    int a = cluster[static_cast<size_t>(e.a)], b = cluster[static_cast<size_t>(e.b)];
    if (a == b) continue;
    if (a > b) std::swap(a, b);
    cross[{a, b}].push_back({e.a, e.b});
  }
  return cross;
}

// `cross` after cluster b joined cluster a.
CrossEdges relabel(const CrossEdges& cross, int a, int b) {
  CrossEdges next;
  for (const auto& [key, edges] : cross) {
    int x = key.first == b ? a : key.first, y = key.second == b ? a : key.second;
    if (x == y) continue;
    if (x > y) std::swap(x, y);
    auto& dst = next[{x, y}];
    dst.insert(dst.end(), edges.begin(), edges.end());
  }
  return next;
}

}  // namespace

ConvexityMergeResult convexity_merge(const SampleSet& samples, const SampleGraph& local, const std::vector<int>& clusters,
                                     const ConvexityMergeOptions& o, const RayScene* scene) {
  ConvexityMergeResult r;
  r.cluster = clusters;
  if (local.num_nodes == 0) return r;
  const int L = absorb_small_clusters(local, r.cluster, o.min_cluster_samples);
  ClusterMerger merger(samples, local.num_nodes, r.cluster, L, o, scene);
  CrossEdges cross = cross_edges(local, r.cluster);
  std::map<std::pair<int, int>, double> cost;
  for (const auto& [key, edges] : cross)
    if (static_cast<int>(edges.size()) >= o.min_shared_edges) cost[key] = merger.pair_cost(key.first, key.second, edges);
  // Greedy: join the cheapest adjacent pair below the threshold, then re-cost the pairs it touches.
  int live = L;
  while (!cost.empty() && live > std::max(1, o.min_clusters)) {
    const auto best = std::min_element(cost.begin(), cost.end(), [](const auto& x, const auto& y) { return x.second < y.second; });
    if (best->second >= o.threshold) break;
    const int a = best->first.first, b = best->first.second;  // merge b into a (a < b)
    ++r.merges;
    --live;
    merger.merge(a, b);
    cross = relabel(cross, a, b);
    std::erase_if(cost, [&](const auto& kv) { return kv.first.first == a || kv.first.second == a || kv.first.first == b || kv.first.second == b; });
    for (const auto& [key, edges] : cross)
      if ((key.first == a || key.second == a) && static_cast<int>(edges.size()) >= o.min_shared_edges)
        cost[key] = merger.pair_cost(key.first, key.second, edges);
  }
  r.cluster = merger.owner();
  r.num_clusters = compact_labels(r.cluster);
  return r;
}

}  // namespace inspire
