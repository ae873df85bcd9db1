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
  // The context (every stride-th sample), normals oriented outward once (its subsets reuse
  // those signs: a subset with a hole is an open surface, where orienting again would be less
  // reliable).
  SampleSet base = sample_subset(samples, base_idx);
  LocalSignatureOptions lo = local;
  lo.threads = 1;
  const std::vector<std::int8_t> sign = orient_normals(base, 1);
  for (Eigen::Index k = 0; k < base.N.rows(); ++k)
    if (sign[static_cast<std::size_t>(k)] < 0) base.N.row(k) *= -1.0f;
  lo.orientation = NormalOrientation::kAsGiven;
  // The probes: every probe_stride-th context sample; only their signatures are made and
  // matched (each from the whole context, or from the context without the segment), and the
  // gain is their mean.
  const int probe_stride = std::max(1, options.probe_stride);
  std::vector<int> probes;
  for (int k = 0; k < static_cast<int>(base_idx.size()); k += probe_stride) probes.push_back(k);
  const CorrespondenceResult base_match = query.match(compute_local_signatures_of(base, probes, lo).signatures);
  for (std::size_t c = 0; c < segments.size(); ++c) {
    std::vector<int> keep;              // the context outside the segment (rows of base)
    std::vector<int> rest_probes;       // the probes among them (rows of that subset)
    std::vector<std::size_t> probe_of;  // ... and their rows in base_match
    for (std::size_t k = 0; k < base_idx.size(); ++k) {
      if (sample_segment[static_cast<std::size_t>(base_idx[k])] == segments[c]) continue;
      if (k % static_cast<std::size_t>(probe_stride) == 0) {
        rest_probes.push_back(static_cast<int>(keep.size()));
        probe_of.push_back(k / static_cast<std::size_t>(probe_stride));
      }
      keep.push_back(static_cast<int>(k));
    }
    if (keep.size() < kMinSamples || keep.size() == base_idx.size() || rest_probes.empty()) continue;
    const CorrespondenceResult without =
        query.match(compute_local_signatures_of(sample_subset(base, keep), rest_probes, lo).signatures);
    double a = 0, b = 0;
    for (std::size_t k = 0; k < rest_probes.size(); ++k) {
      a += without.score[k];
      b += base_match.score[probe_of[k]];
    }
    gain[c] = static_cast<float>((a - b) / static_cast<double>(rest_probes.size()));
  }
  return gain;
}

}  // namespace inspire
