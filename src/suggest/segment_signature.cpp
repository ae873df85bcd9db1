#include "suggest/segment_signature.h"

#include <algorithm>

#include "descriptors/d3.h"
#include "sampling/sample_surface.h"

namespace inspire {

namespace {

// D3 of the samples idx (fewer than 2: empty).
Signature subset_signature(const SampleSet& samples, const std::vector<int>& idx) {
  if (idx.size() < 2) return {};
  D3Options o;
  o.bins = 16;  // segments have few samples: a coarser base keeps the histogram populated
  o.distance_normalization = DistanceNormalization::kMaxPairwise;  // shape, not size or place
  o.parallel = false;
  return d3_signature(sample_subset(samples, idx), o);
}

}  // namespace

std::vector<Signature> segment_signatures(const SampleSet& samples, const std::vector<int>& sample_segment, int num_segments) {
  std::vector<std::vector<int>> idx(static_cast<std::size_t>(std::max(0, num_segments)));
  for (int i = 0; i < samples.size() && i < static_cast<int>(sample_segment.size()); ++i) {
    const int s = sample_segment[static_cast<std::size_t>(i)];
    if (s >= 0 && s < num_segments) idx[static_cast<std::size_t>(s)].push_back(i);
  }
  std::vector<Signature> out(idx.size());
  for (std::size_t s = 0; s < idx.size(); ++s) out[s] = subset_signature(samples, idx[s]);
  return out;
}

}  // namespace inspire
