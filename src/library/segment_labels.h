// Compact bytes of a model's segmentation for the library store: the segment of every face
// and of every sample.
#pragma once

#include <cstdint>
#include <vector>

namespace inspire {

struct SegmentLabels {
  std::vector<int> face_segment;    // F labels
  std::vector<int> sample_segment;  // N labels
};

// Layout (little-endian): "ISL" magic, version byte, uint32 F, uint32 N, F then N uint16
// labels, uint64 FNV-1a of everything before it.
std::vector<std::uint8_t> segment_labels_to_bytes(const SegmentLabels& labels);
// Throws InputError for a truncated or corrupted blob.
SegmentLabels segment_labels_from_bytes(const std::vector<std::uint8_t>& bytes);

}  // namespace inspire
