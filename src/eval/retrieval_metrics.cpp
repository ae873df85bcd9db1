#include "eval/retrieval_metrics.h"

#include <algorithm>
#include <cmath>

namespace inspire {

RetrievalScores score_ranking(const std::vector<std::string>& ranked, const std::string& cls, int relevant) {
  RetrievalScores s;
  if (relevant <= 0 || ranked.empty()) return s;
  s.count = 1;
  s.nn = ranked[0] == cls ? 1 : 0;
  const size_t k1 = std::min(ranked.size(), static_cast<size_t>(relevant));
  const size_t k2 = std::min(ranked.size(), static_cast<size_t>(2 * relevant));
  int hits1 = 0, hits2 = 0;
  double dcg = 0, ideal = 0;
  for (size_t i = 0; i < ranked.size(); ++i) {
    if (ranked[i] != cls) continue;
    if (i < k1) ++hits1;
    if (i < k2) ++hits2;
    // Shilane et al.: DCG_1 = G_1, DCG_i = DCG_{i-1} + G_i / log2(i).
    dcg += i == 0 ? 1.0 : 1.0 / std::log2(static_cast<double>(i + 1));
  }
  s.ft = static_cast<double>(hits1) / relevant;
  s.st = static_cast<double>(hits2) / relevant;
  for (int i = 0; i < relevant; ++i) ideal += i == 0 ? 1.0 : 1.0 / std::log2(static_cast<double>(i + 1));
  s.dcg = dcg / ideal;
  return s;
}

void accumulate(RetrievalScores& t, const RetrievalScores& o) {
  t.nn += o.nn;
  t.ft += o.ft;
  t.st += o.st;
  t.dcg += o.dcg;
  t.count += o.count;
}

RetrievalScores finish_mean(const RetrievalScores& t) {
  RetrievalScores m = t;
  if (t.count > 0) {
    m.nn /= t.count;
    m.ft /= t.count;
    m.st /= t.count;
    m.dcg /= t.count;
  }
  return m;
}

std::vector<double> interpolated_precision(const std::vector<std::string>& ranked_classes, const std::string& query_class,
                                           int relevant_count, int levels) {
  if (relevant_count <= 0 || levels < 2) return {};
  // (recall, precision) after each relevant result, then the running maximum from the end.
  std::vector<std::pair<double, double>> points;
  int found = 0;
  for (std::size_t k = 0; k < ranked_classes.size() && found < relevant_count; ++k)
    if (ranked_classes[k] == query_class) {
      ++found;
      points.emplace_back(static_cast<double>(found) / relevant_count, static_cast<double>(found) / static_cast<double>(k + 1));
    }
  std::vector<double> out(static_cast<std::size_t>(levels), 0.0);
  for (int l = 0; l < levels; ++l) {
    const double r = static_cast<double>(l) / (levels - 1);
    for (const auto& [recall, precision] : points)
      if (recall >= r - 1e-12) out[static_cast<std::size_t>(l)] = std::max(out[static_cast<std::size_t>(l)], precision);
  }
  return out;
}

}  // namespace inspire
