#include "suggest/query_scale.h"

#include <algorithm>
#include <numeric>

namespace inspire {

namespace {

float median(std::vector<float>& v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

float estimate_query_scale(const MatX3f& query_P, const std::vector<const MatX3f*>& models,
                           const std::vector<CorrespondenceResult>& matches, const QueryScaleOptions& o) {
  std::vector<float> per_model;
  for (std::size_t k = 0; k < models.size() && k < matches.size(); ++k) {
    const MatX3f& P = *models[k];
    const CorrespondenceResult& cr = matches[k];
    const std::size_t n = std::min(cr.score.size(), static_cast<std::size_t>(P.rows()));
    std::vector<int> voters(n);
    std::iota(voters.begin(), voters.end(), 0);
    const std::size_t keep = static_cast<std::size_t>(std::clamp(o.confident, 0.0f, 1.0f) * static_cast<float>(n));
    std::partial_sort(voters.begin(), voters.begin() + static_cast<std::ptrdiff_t>(keep), voters.end(), [&](int a, int b) {
      return cr.score[static_cast<std::size_t>(a)] > cr.score[static_cast<std::size_t>(b)];
    });
    voters.resize(keep);
    // A fixed subsample of the voters' pairs: every 7th voter against every 11th after it.
    std::vector<float> ratios;
    for (std::size_t a = 0; a < voters.size(); a += 7)
      for (std::size_t b = a + 3; b < voters.size(); b += 11) {
        const int i = voters[a], j = voters[b];
        const int qi = cr.best_match[static_cast<std::size_t>(i)], qj = cr.best_match[static_cast<std::size_t>(j)];
        if (qi < 0 || qj < 0 || qi >= query_P.rows() || qj >= query_P.rows()) continue;
        const float dq = (query_P.row(qi) - query_P.row(qj)).norm();
        const float dm = (P.row(i) - P.row(j)).norm();
        if (dq > o.min_distance && dm > 0.5f * o.min_distance) ratios.push_back(dm / dq);
      }
    if (!ratios.empty()) per_model.push_back(median(ratios));
  }
  if (per_model.empty()) return 1.0f;
  return std::clamp(median(per_model), std::min(o.min_scale, 1.0f), 1.0f);
}

SampleSet rescale_samples(const SampleSet& samples, float scale, bool scale_sdf) {
  SampleSet s = samples;
  if (s.P.rows() == 0) return s;
  const Vec3 c = s.P.colwise().mean().transpose();
  for (Eigen::Index i = 0; i < s.P.rows(); ++i) s.P.row(i) = (c + scale * (s.P.row(i).transpose() - c)).transpose();
  if (scale_sdf)
    for (float& v : s.sdf) v *= scale;
  return s;
}

}  // namespace inspire
