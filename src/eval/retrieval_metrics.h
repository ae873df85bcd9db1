// Retrieval quality measures of the Princeton Shape Benchmark (Shilane et al. 2004):
// nearest neighbour, first tier, second tier and discounted cumulative gain.
#pragma once

#include <string>
#include <vector>

namespace inspire {

struct RetrievalScores {
  double nn = 0;   // share of queries whose top-1 result is of the query's class
  double ft = 0;   // first tier: share of the class in the top C-1 (C = class size in the library)
  double st = 0;   // second tier: share of the class in the top 2(C-1)
  double dcg = 0;  // normalized discounted cumulative gain
  int count = 0;   // number of queries scored
};

// Scores of one query given its ranked result classes (best first, the query itself already
// removed) and the number of relevant results in the library (C-1 for leave-one-out, C for a
// separate query set). Queries with no relevant results are not scorable: count stays 0.
RetrievalScores score_ranking(const std::vector<std::string>& ranked_classes, const std::string& query_class,
                              int relevant_count);

// Running mean over queries.
void accumulate(RetrievalScores& total, const RetrievalScores& one);
RetrievalScores finish_mean(const RetrievalScores& total);

}  // namespace inspire
