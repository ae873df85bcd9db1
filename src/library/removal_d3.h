// Removal signatures (the removal cue and partial retrieval of suggest/suggest.h; not in the
// paper): the D3 of a model's samples without each of its segments. A query that is "this
// model minus a part" is most like the model without that part. These depend only on the
// model, so the indexer stores them (blob kind "removal") and a query only compares.
#pragma once

#include <cstdint>
#include <vector>

#include "core/mesh.h"
#include "descriptors/histogram_pyramid.h"

namespace inspire {

struct RemovalOptions {
  int stride = 6;                   // D3 of every stride-th sample (500 of 3000; < 1: none made)
  float min_segment_share = 0.01f;  // segments below this share of the samples get no signature
  float max_segment_share = 0.5f;   // ... nor above it (as SuggestOptions' eligible segments)
  bool operator==(const RemovalOptions&) const = default;
};

// A model's removal signatures. A value type.
struct RemovalSignatures {
  RemovalOptions options;   // what they were made with
  std::vector<Signature> d3;  // [0] the whole model, [1 + s] without segment s (empty: not made:
                              // segment outside the shares, fewer than 8 samples left, no SDF)

  // Bytes for the library store (little-endian): magic "IRM", version 1, int32 stride, float32
  // min and max share, uint32 count, then per entry uint32 length (0: empty) and
  // Signature::to_bytes (each with its own checksum).
  std::vector<std::uint8_t> to_bytes() const;
  // Throws InputError naming the problem for a truncated, corrupted or wrong-version blob.
  static RemovalSignatures from_bytes(const std::vector<std::uint8_t>& bytes);
  // Whether they have one entry per segment of `sample_segment` (plus the whole model), as
  // removal_signatures makes them for it: else they belong to another segmentation (stale).
  bool fits(const std::vector<int>& sample_segment) const;
};

// The D3 (default D3Options, one thread) of every stride-th sample of `samples`, leaving out
// those of `skip_segment` in `sample_segment` (nullptr: none), with the SDF values as sampled on
// the whole shape. Empty for stride < 1, fewer than 8 samples, or no SDF values.
Signature removal_d3(const SampleSet& samples, int stride, const std::vector<int>* sample_segment = nullptr,
                     int skip_segment = -1);

// removal_d3 of the whole shape and of the shape without each segment (segments numbered 0 to
// max(sample_segment); shares are sample shares). `sample_segment` has one entry per sample
// (else every entry is empty). About 8 ms per LPSB model (3000 samples, ~15 segments, 1 core).
RemovalSignatures removal_signatures(const SampleSet& samples, const std::vector<int>& sample_segment,
                                     const RemovalOptions& options = {});

}  // namespace inspire
