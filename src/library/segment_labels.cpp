#include "library/segment_labels.h"

#include <cstring>
#include <string>

#include "core/error.h"
#include "core/fnv1a.h"

namespace inspire {
namespace {
void put_u32(std::vector<std::uint8_t>& o, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) o.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
}
}  // namespace

std::vector<std::uint8_t> segment_labels_to_bytes(const SegmentLabels& l) {
  std::vector<std::uint8_t> o = {'I', 'S', 'L', 1};
  put_u32(o, static_cast<std::uint32_t>(l.face_segment.size()));
  put_u32(o, static_cast<std::uint32_t>(l.sample_segment.size()));
  for (const auto* v : {&l.face_segment, &l.sample_segment})
    for (int s : *v) {
      if (s < 0 || s > 65535) throw std::invalid_argument("segment label out of range");
      o.push_back(static_cast<std::uint8_t>(s & 0xff));
      o.push_back(static_cast<std::uint8_t>(s >> 8));
    }
  const std::uint64_t h = fnv1a64(o.data(), o.size());
  for (int k = 0; k < 8; ++k) o.push_back(static_cast<std::uint8_t>(h >> (8 * k)));
  return o;
}

SegmentLabels segment_labels_from_bytes(const std::vector<std::uint8_t>& b) {
  auto fail = [](const char* why) { throw InputError(std::string("segment labels blob: ") + why); };
  if (b.size() < 20 || std::memcmp(b.data(), "ISL", 3) != 0) fail("not a segment label blob");
  if (b[3] != 1) fail("unsupported version");
  auto u32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) v |= static_cast<std::uint32_t>(b[at + static_cast<std::size_t>(k)]) << (8 * k);
    return v;
  };
  const std::size_t f = u32(4), n = u32(8);
  if (b.size() != 12 + 2 * (f + n) + 8) fail("truncated or wrong size");
  std::uint64_t h = 0;
  for (int k = 0; k < 8; ++k) h |= static_cast<std::uint64_t>(b[b.size() - 8 + static_cast<std::size_t>(k)]) << (8 * k);
  if (h != fnv1a64(b.data(), b.size() - 8)) fail("checksum mismatch (corrupted)");
  SegmentLabels l;
  l.face_segment.resize(f);
  l.sample_segment.resize(n);
  std::size_t at = 12;
  for (auto* v : {&l.face_segment, &l.sample_segment})
    for (int& s : *v) {
      s = b[at] | (b[at + 1] << 8);
      at += 2;
    }
  return l;
}

}  // namespace inspire
