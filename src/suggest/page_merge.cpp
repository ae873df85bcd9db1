#include "suggest/page_merge.h"

#include <cmath>
#include <cstddef>

namespace inspire {

std::vector<MergedCard> merge_pages(const std::vector<std::vector<float>>& relevance) {
  std::vector<std::size_t> next(relevance.size(), 0);
  std::size_t total = 0;
  for (const auto& page : relevance) total += page.size();
  std::vector<MergedCard> out;
  out.reserve(total);
  while (out.size() < total) {
    int best = -1;
    for (std::size_t l = 0; l < relevance.size(); ++l) {
      if (next[l] >= relevance[l].size()) continue;
      const float v = relevance[l][next[l]];
      const float b = best < 0 ? 0 : relevance[static_cast<std::size_t>(best)][next[static_cast<std::size_t>(best)]];
      // NaN never wins over a number (a damaged value must not jump the queue).
      if (best < 0 || v > b || (std::isnan(b) && !std::isnan(v))) best = static_cast<int>(l);
    }
    const std::size_t b = static_cast<std::size_t>(best);
    out.push_back({best, static_cast<int>(next[b]++)});
  }
  return out;
}

}  // namespace inspire
