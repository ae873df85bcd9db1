#include "search/mmr.h"

#include <algorithm>
#include <limits>

namespace inspire {

std::vector<int> mmr_diversify(const std::vector<int>& candidates, const std::vector<float>& relevance,
                               const std::function<float(int, int)>& similarity, const MmrOptions& options) {
  const size_t n = std::min(candidates.size(), relevance.size());
  const size_t want = std::min(n, static_cast<size_t>(std::max(0, options.count)));
  std::vector<int> out;
  out.reserve(want);
  std::vector<char> used(n, 0);
  // max_sim[k]: the largest similarity of candidate k to anything already chosen; updated
  // incrementally so each step costs one similarity per remaining candidate.
  std::vector<float> max_sim(n, -std::numeric_limits<float>::infinity());
  const float lambda = options.lambda;
  for (size_t step = 0; step < want; ++step) {
    size_t best = n;
    float best_score = -std::numeric_limits<float>::infinity();
    float top = -std::numeric_limits<float>::infinity();
    for (size_t k = 0; k < n; ++k)
      if (!used[k]) top = std::max(top, relevance[k]);
    for (size_t k = 0; k < n; ++k) {
      if (used[k] || relevance[k] < top - options.margin) continue;
      // D1 is the most relevant; later picks trade relevance against redundancy.
      const float score = step == 0 ? relevance[k] : lambda * relevance[k] - (1 - lambda) * max_sim[k];
      if (best == n || score > best_score) {
        best_score = score;
        best = k;
      }
    }
    if (best == n) break;
    used[best] = 1;
    out.push_back(candidates[best]);
    for (size_t k = 0; k < n; ++k)
      if (!used[k]) max_sim[k] = std::max(max_sim[k], similarity(candidates[k], candidates[best]));
  }
  return out;
}

}  // namespace inspire
