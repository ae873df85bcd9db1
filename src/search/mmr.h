// Diversification of a ranked result list by Maximal Marginal Relevance (Carbonell and
// Goldstein 1998), as the paper uses it (section 2, "Diversification").
#pragma once

#include <functional>
#include <limits>
#include <vector>

namespace inspire {

struct MmrOptions {
  float lambda = 0.3f;  // diversity coefficient: 1 keeps the ranking, 0 is maximal diversity (paper: 0.3)
  int count = 12;       // how many diversified results to produce (<= candidates)
  // Relevance before diversity: each pick is made only among the candidates whose relevance is
  // within this margin of the most relevant one left (infinity: plain MMR over all candidates).
  float margin = std::numeric_limits<float>::infinity();
};

// Reorders `candidates` (indices, best first by relevance) into a diversified sequence
// D1..Dcount: D1 is the most relevant, then each next Di maximizes
//   lambda * relevance[D] - (1 - lambda) * max_{j < i} similarity(D, Dj)
// among the candidates within options.margin of the most relevant candidate left.
// relevance[k] is the similarity of candidates[k] to the query (same order as candidates);
// similarity(a, b) takes two candidate indices (values from `candidates`) and returns their
// similarity in the same units as relevance. Called O(count * candidates) times.
std::vector<int> mmr_diversify(const std::vector<int>& candidates, const std::vector<float>& relevance,
                               const std::function<float(int, int)>& similarity, const MmrOptions& options = {});

}  // namespace inspire
