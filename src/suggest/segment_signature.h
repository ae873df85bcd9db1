// Shape signatures of a model's segments, to compare parts with each other (duplicate
// suggestions, the feedback options, and the consensus's counterparts). Not in the paper,
// which compares parts by their samples' local signatures only.
#pragma once

#include <vector>

#include "descriptors/histogram_pyramid.h"
#include "core/mesh.h"

namespace inspire {

// D3 signature (descriptors/d3.h, 16 bins) of the samples of each segment 0 .. num_segments - 1,
// distances normalized by the segment's own extent: its shape, not its size or place.
// samples: N samples; sample_segment: N labels (others than 0 .. num_segments - 1 belong to no
// segment). Returns num_segments signatures, empty for a segment of fewer than 2 samples.
std::vector<Signature> segment_signatures(const SampleSet& samples, const std::vector<int>& sample_segment, int num_segments);

}  // namespace inspire
