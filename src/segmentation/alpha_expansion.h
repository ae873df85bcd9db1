// Multi-label energy minimization by alpha-expansion (Boykov, Veksler and Zabih, "Fast
// Approximate Energy Minimization via Graph Cuts", PAMI 2001) with Potts pairwise terms, each
// expansion move solved as a min cut (Boykov-Kolmogorov maxflow).
#pragma once

#include <vector>

namespace inspire {

struct AlphaExpansionOptions {
  int max_cycles = 6;  // full sweeps over the labels; stops early when a sweep gains nothing
  // Also stop after a sweep that lowered the energy by less than this share of it (0: run until
  // a sweep gains nothing, the exact local minimum of the expansion moves).
  double min_cycle_gain = 0;
};

// Potts edge: costs `weight` (>= 0) when nodes a and b take different labels.
struct PottsEdge {
  int a = 0;
  int b = 0;
  float weight = 0;
};

struct AlphaExpansionResult {
  std::vector<int> labels;  // N labels in [0, L)
  double energy = 0;        // sum of unary costs plus cut Potts weights
  int cycles = 0;           // sweeps run
};

// Minimizes E(l) = sum_p unary[p * L + l_p] + sum_edges weight * [l_a != l_b].
// `unary` is N by L row-major (finite; large values forbid a label). `init` (N labels in [0, L),
// or empty: the per-node unary minimum) is the starting labeling. Nodes with `fixed[p]` true
// (when `fixed` is non-empty) keep their initial label. Negative weights are treated as 0;
// out-of-range edges are ignored.
AlphaExpansionResult alpha_expansion(const std::vector<float>& unary, int num_labels, const std::vector<PottsEdge>& edges,
                                     const std::vector<int>& init = {}, const std::vector<char>& fixed = {},
                                     const AlphaExpansionOptions& options = {});

}  // namespace inspire
