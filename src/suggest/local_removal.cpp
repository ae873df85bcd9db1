#include "suggest/local_removal.h"

#include <algorithm>

#include "sampling/sample_surface.h"

namespace inspire {

namespace {

constexpr std::size_t kMinSamples = 16;  // fewer samples left say nothing about the rest

}  // namespace

std::vector<float> local_removal_gains(const SampleSet& samples, const std::vector<int>& sample_segment,
                                       const std::vector<int>& segments, const CorrespondenceIndex& query,
                                       const LocalSignatureOptions& local, const LocalRemovalOptions& options) {
  std::vector<float> gain(segments.size(), 0.0f);
  const int stride = std::max(1, options.stride);
  if (segments.empty() || sample_segment.size() != static_cast<std::size_t>(samples.size()) ||
      samples.sdf.size() != static_cast<std::size_t>(samples.size()))
    return gain;
  std::vector<int> base_idx;
  for (int i = 0; i < samples.size(); i += stride) base_idx.push_back(i);
  if (base_idx.size() < kMinSamples) return gain;
  // The whole subsample, normals oriented outward once; the subsets reuse those signs (a subset
  // with a hole is an open surface, where orienting again would be less reliable).
  LocalSignatureOptions lo = local;
  lo.threads = 1;
  const LocalSignatureResult base = compute_local_signatures(sample_subset(samples, base_idx), lo);
  const CorrespondenceResult base_match = query.match(base.signatures);
  lo.orientation = NormalOrientation::kAsGiven;
  for (std::size_t c = 0; c < segments.size(); ++c) {
    std::vector<int> idx, pos;  // subsample outside the segment, and their rows in the base
    for (std::size_t k = 0; k < base_idx.size(); ++k)
      if (sample_segment[static_cast<std::size_t>(base_idx[k])] != segments[c]) {
        idx.push_back(base_idx[k]);
        pos.push_back(static_cast<int>(k));
      }
    if (idx.size() < kMinSamples || idx.size() == base_idx.size()) continue;
    SampleSet rest = sample_subset(samples, idx);
    for (std::size_t k = 0; k < idx.size(); ++k)
      if (base.normal_sign[static_cast<std::size_t>(pos[k])] < 0) rest.N.row(static_cast<Eigen::Index>(k)) *= -1.0f;
    const CorrespondenceResult without = query.match(compute_local_signatures(rest, lo).signatures);
    double a = 0, b = 0;
    for (std::size_t k = 0; k < idx.size(); ++k) {
      a += without.score[k];
      b += base_match.score[static_cast<std::size_t>(pos[k])];
    }
    gain[c] = static_cast<float>((a - b) / static_cast<double>(idx.size()));
  }
  return gain;
}

}  // namespace inspire
