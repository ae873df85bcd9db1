// Retrieval quality measures of the Princeton Shape Benchmark (Shilane et al. 2004):
// nearest neighbour, first tier, second tier, discounted cumulative gain, and the
// precision-recall curve.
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

// The precision-recall curve of one query: interpolated precision (the best precision at any
// rank whose recall is at least r) at the `levels` recall levels r = 0, 1/(levels-1), ..., 1
// (11 levels: the TREC 11-point curve). Empty when relevant_count <= 0 or levels < 2.
std::vector<double> interpolated_precision(const std::vector<std::string>& ranked_classes, const std::string& query_class,
                                           int relevant_count, int levels = 11);

// Running mean over queries.
void accumulate(RetrievalScores& total, const RetrievalScores& one);
RetrievalScores finish_mean(const RetrievalScores& total);

}  // namespace inspire
