#include "segmentation/alpha_expansion.h"

#include <maxflow-3.0/maxflow/graph.h>

#include <algorithm>
#include <cmath>

namespace inspire {

namespace {

using FlowGraph = maxflow::Graph<float, float, float>;

double energy_of(const std::vector<float>& unary, int L, const std::vector<PottsEdge>& edges, const std::vector<int>& l) {
  double e = 0;
  for (size_t p = 0; p < l.size(); ++p) e += unary[p * static_cast<size_t>(L) + static_cast<size_t>(l[p])];
  for (const auto& ed : edges)
    if (l[static_cast<size_t>(ed.a)] != l[static_cast<size_t>(ed.b)]) e += std::max(0.0f, ed.weight);
  return e;
}

}  // namespace

AlphaExpansionResult alpha_expansion(const std::vector<float>& unary, int num_labels, const std::vector<PottsEdge>& edges_in,
                                     const std::vector<int>& init, const std::vector<char>& fixed,
                                     const AlphaExpansionOptions& options) {
  AlphaExpansionResult r;
  const int L = std::max(1, num_labels);
  const int n = static_cast<int>(unary.size() / static_cast<size_t>(L));
  std::vector<PottsEdge> edges;
  edges.reserve(edges_in.size());
  for (const auto& e : edges_in)
    if (e.a >= 0 && e.b >= 0 && e.a < n && e.b < n && e.a != e.b && e.weight > 0) edges.push_back(e);
  const bool has_fixed = static_cast<int>(fixed.size()) == n;

  std::vector<int>& l = r.labels;
  if (static_cast<int>(init.size()) == n) {
    l = init;
    for (int& x : l) x = std::clamp(x, 0, L - 1);
  } else {
    l.assign(static_cast<size_t>(n), 0);
    for (int p = 0; p < n; ++p) {
      const float* u = unary.data() + static_cast<size_t>(p) * static_cast<size_t>(L);
      l[static_cast<size_t>(p)] = static_cast<int>(std::min_element(u, u + L) - u);
    }
  }
  r.energy = energy_of(unary, L, edges, l);
  if (n == 0 || L == 1) return r;

  // Total Potts weight at each node: a node whose unary cost rises by more than this when it
  // switches to alpha can never switch in an optimal move (reverting it alone would lower the
  // energy), so it stays out of the flow graph (exact; on the 304 LPSB models it drops most
  // nodes from most moves).
  std::vector<double> wsum(static_cast<size_t>(n), 0.0);
  for (const auto& e : edges) {
    wsum[static_cast<size_t>(e.a)] += e.weight;
    wsum[static_cast<size_t>(e.b)] += e.weight;
  }
  std::vector<int> node_of(static_cast<size_t>(n), -1);
  // Labelling version at which each label's expansion last found nothing: expanding it again on
  // the same labelling finds nothing again, so it is skipped (exact).
  long version = 0;
  std::vector<long> failed_at(static_cast<size_t>(L), -1);
  std::vector<int> cand;
  for (int cycle = 0; cycle < options.max_cycles; ++cycle) {
    ++r.cycles;
    bool improved = false;
    const double energy_before = r.energy;
    for (int alpha = 0; alpha < L; ++alpha) {
      if (failed_at[static_cast<size_t>(alpha)] == version) continue;
      // Binary variable per free node not already labelled alpha: SINK (x = 1) = switch to alpha.
      int m = 0;
      for (int p = 0; p < n; ++p) {
        const int lp = l[static_cast<size_t>(p)];
        const float* u = unary.data() + static_cast<size_t>(p) * static_cast<size_t>(L);
        const bool free = !(has_fixed && fixed[static_cast<size_t>(p)]) && lp != alpha &&
                          static_cast<double>(u[alpha]) - static_cast<double>(u[lp]) <= wsum[static_cast<size_t>(p)];
        node_of[static_cast<size_t>(p)] = free ? m++ : -1;
      }
      if (m == 0) {
        failed_at[static_cast<size_t>(alpha)] = version;
        continue;
      }
      FlowGraph g(m, static_cast<int>(edges.size()));
      g.add_node(m);
      for (int p = 0; p < n; ++p) {
        const int v = node_of[static_cast<size_t>(p)];
        if (v < 0) continue;
        const float* u = unary.data() + static_cast<size_t>(p) * static_cast<size_t>(L);
        // cap_source is paid when v ends in SINK (x = 1), cap_sink when in SOURCE (x = 0).
        g.add_tweights(v, u[alpha], u[l[static_cast<size_t>(p)]]);  // float capacities: ample for costs ~1e-3..1e3
      }
      for (const auto& e : edges) {
        const int va = node_of[static_cast<size_t>(e.a)], vb = node_of[static_cast<size_t>(e.b)];
        if (va < 0 && vb < 0) continue;  // constant term
        const int la = l[static_cast<size_t>(e.a)], lb = l[static_cast<size_t>(e.b)];
        const double w = e.weight;
        if (va < 0 || vb < 0) {
          // One end is fixed at label lf (alpha or its own fixed label): unary on the free end.
          const int v = va < 0 ? vb : va;
          const int lfree = va < 0 ? lb : la;
          const int lf = va < 0 ? la : lb;
          const double keep = (lfree != lf) ? w : 0.0, sw = (alpha != lf) ? w : 0.0;
          g.add_tweights(v, static_cast<float>(sw), static_cast<float>(keep));
          continue;
        }
        // E(0,0)=A, E(0,1)=B, E(1,0)=C, E(1,1)=D=0 with x = 1 meaning "switch to alpha".
        const double A = (la != lb) ? w : 0.0, B = w, C = w;  // la, lb != alpha here
        // E = A + (C - A) x_a + (D - C) x_b + (B + C - A - D)(1 - x_a) x_b
        const double ca = C - A;
        if (ca >= 0) g.add_tweights(va, static_cast<float>(ca), 0.0f); else g.add_tweights(va, 0.0f, static_cast<float>(-ca));
        g.add_tweights(vb, 0.0f, static_cast<float>(C));  // (D - C) x_b = -C x_b  ->  constant -C plus C (1 - x_b)
        g.add_edge(va, vb, static_cast<float>(B + C - A), 0.0f);
      }
      g.maxflow();
      cand = l;
      bool changed = false;
      for (int p = 0; p < n; ++p) {
        const int v = node_of[static_cast<size_t>(p)];
        if (v >= 0 && g.what_segment(v) == FlowGraph::SINK) {
          cand[static_cast<size_t>(p)] = alpha;
          changed = true;
        }
      }
      const double e = changed ? energy_of(unary, L, edges, cand) : r.energy;
      if (changed && e < r.energy - 1e-9 * std::max(1.0, std::abs(r.energy))) {
        r.energy = e;
        l.swap(cand);
        improved = true;
        ++version;
      } else {
        failed_at[static_cast<size_t>(alpha)] = version;
      }
    }
    if (!improved) break;
    if (options.min_cycle_gain > 0 && energy_before - r.energy < options.min_cycle_gain * std::abs(energy_before)) break;
  }
  return r;
}

}  // namespace inspire
