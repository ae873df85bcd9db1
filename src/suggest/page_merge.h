// Pages of suggestions from several libraries ranked together (issue 30): each library's page
// keeps its own order, and the pages are interleaved by relevance, the next card always the
// one, among each library's next, whose model is most similar to the query (the D3 similarity
// every library measures alike), so a library's good cards are not buried under another's
// weak ones.
#pragma once

#include <vector>

namespace inspire {

// One card of the merged page.
struct MergedCard {
  int library = 0;  // index into the pages
  int position = 0; // 0-based position on that library's page
};

// relevance[l][k]: the relevance of card k of library l's page (its model's similarity to the
// query; pages in their own order). Returns every card once, interleaved: a stable k-way
// merge that takes the library whose next card is the most relevant (ties: the lower library).
std::vector<MergedCard> merge_pages(const std::vector<std::vector<float>>& relevance);

}  // namespace inspire
