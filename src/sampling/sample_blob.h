// Compact bytes of a SampleSet for the library store (positions, normals, faces, SDF), so
// later stages (segmentation, local signatures) can run on an old library without
// re-reading and re-sampling its meshes.
#pragma once

#include <cstdint>
#include <vector>

#include "core/mesh.h"

namespace inspire {

// Layout (little-endian): "ISS" magic, version byte, uint32 N, uint8 has_sdf, then N*3 float
// positions, N*3 float normals, N int32 faces, N float sdf (when present), uint64 FNV-1a.
std::vector<std::uint8_t> samples_to_bytes(const SampleSet& samples);

// Parses samples_to_bytes output; throws InputError for a truncated or corrupted blob.
SampleSet samples_from_bytes(const std::uint8_t* data, std::size_t size);
inline SampleSet samples_from_bytes(const std::vector<std::uint8_t>& b) { return samples_from_bytes(b.data(), b.size()); }

}  // namespace inspire
