// FNV-1a (Fowler, Noll and Vo) hashes of byte strings: the checksums of the library's blobs
// (samples, local signatures and recipes, segment labels, panoramas: 64-bit; signature pyramids:
// 32-bit). Not for security: they catch damaged bytes, not chosen ones. Pure, reentrant.
#pragma once

#include <cstddef>
#include <cstdint>

namespace inspire {

inline std::uint64_t fnv1a64(const std::uint8_t* p, std::size_t n) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

inline std::uint32_t fnv1a32(const std::uint8_t* p, std::size_t n) {
  std::uint32_t h = 2166136261u;
  for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 16777619u;
  return h;
}

}  // namespace inspire
