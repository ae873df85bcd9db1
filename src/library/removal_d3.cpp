#include "library/removal_d3.h"

#include <algorithm>
#include <cstring>
#include <string>

#include "core/error.h"
#include "descriptors/d3.h"
#include "sampling/sample_surface.h"

namespace inspire {

namespace {

void put_u32(std::vector<std::uint8_t>& o, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) o.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
}

void put_f32(std::vector<std::uint8_t>& o, float f) {
  std::uint32_t v = 0;
  std::memcpy(&v, &f, sizeof v);
  put_u32(o, v);
}

}  // namespace

std::vector<std::uint8_t> RemovalSignatures::to_bytes() const {
  std::vector<std::uint8_t> o = {'I', 'R', 'M', 1};
  put_u32(o, static_cast<std::uint32_t>(options.stride));
  put_f32(o, options.min_segment_share);
  put_f32(o, options.max_segment_share);
  put_u32(o, static_cast<std::uint32_t>(d3.size()));
  for (const Signature& s : d3) {
    if (s.empty()) {
      put_u32(o, 0);
      continue;
    }
    const std::vector<std::uint8_t> b = s.to_bytes();
    put_u32(o, static_cast<std::uint32_t>(b.size()));
    o.insert(o.end(), b.begin(), b.end());
  }
  return o;
}

RemovalSignatures RemovalSignatures::from_bytes(const std::vector<std::uint8_t>& b) {
  auto fail = [](const std::string& why) { throw InputError("removal signatures blob: " + why); };
  if (b.size() < 20 || std::memcmp(b.data(), "IRM", 3) != 0) fail("not a removal signatures blob");
  if (b[3] != 1) fail("unsupported version " + std::to_string(b[3]));
  std::size_t at = 4;
  auto u32 = [&] {
    if (at + 4 > b.size()) fail("truncated");
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) v |= static_cast<std::uint32_t>(b[at + static_cast<std::size_t>(k)]) << (8 * k);
    at += 4;
    return v;
  };
  auto f32 = [&] {
    const std::uint32_t v = u32();
    float f = 0;
    std::memcpy(&f, &v, sizeof f);
    return f;
  };
  RemovalSignatures r;
  r.options.stride = static_cast<int>(u32());
  r.options.min_segment_share = f32();
  r.options.max_segment_share = f32();
  const std::uint32_t count = u32();
  if (count > (b.size() - at) / 4) fail("entry count " + std::to_string(count) + " does not fit the blob");
  r.d3.resize(count);
  for (Signature& s : r.d3) {
    const std::uint32_t len = u32();
    if (len == 0) continue;
    if (len > b.size() - at) fail("truncated signature");
    s = Signature::from_bytes(b.data() + at, len);  // throws InputError naming the problem
    at += len;
  }
  if (at != b.size()) fail("trailing bytes");
  return r;
}

Signature removal_d3(const SampleSet& samples, int stride, const std::vector<int>* sample_segment, int skip_segment) {
  if (static_cast<int>(samples.sdf.size()) != samples.size() || stride < 1) return {};
  std::vector<int> idx;
  for (int i = 0; i < samples.size(); i += stride)
    if (!sample_segment || (*sample_segment)[static_cast<std::size_t>(i)] != skip_segment) idx.push_back(i);
  if (idx.size() < 8) return {};
  D3Options o;  // the library's default D3 (as analyze_mesh computes it)
  o.parallel = false;
  return d3_signature(sample_subset(samples, idx), o);
}

namespace {

int segment_count(const std::vector<int>& sample_segment) {
  int segments = 0;
  for (int s : sample_segment) segments = std::max(segments, s + 1);
  return segments;
}

}  // namespace

bool RemovalSignatures::fits(const std::vector<int>& sample_segment) const {
  return d3.size() == static_cast<std::size_t>(segment_count(sample_segment)) + 1;
}

RemovalSignatures removal_signatures(const SampleSet& samples, const std::vector<int>& sample_segment,
                                     const RemovalOptions& options) {
  RemovalSignatures r;
  r.options = options;
  const int segments = segment_count(sample_segment);
  r.d3.resize(static_cast<std::size_t>(segments) + 1);
  if (static_cast<int>(sample_segment.size()) != samples.size()) return r;
  r.d3[0] = removal_d3(samples, options.stride);
  if (r.d3[0].empty()) return r;
  std::vector<int> count(static_cast<std::size_t>(segments), 0);
  for (int s : sample_segment)
    if (s >= 0) ++count[static_cast<std::size_t>(s)];
  const float total = static_cast<float>(std::max<std::size_t>(1, sample_segment.size()));
  for (int s = 0; s < segments; ++s) {
    const float share = static_cast<float>(count[static_cast<std::size_t>(s)]) / total;
    if (share >= options.min_segment_share && share <= options.max_segment_share)
      r.d3[static_cast<std::size_t>(s) + 1] = removal_d3(samples, options.stride, &sample_segment, s);
  }
  return r;
}

}  // namespace inspire
