#include "sampling/sample_blob.h"

#include <cstring>

#include "core/error.h"
#include "core/fnv1a.h"

namespace inspire {
namespace {

template <class T>
void put(std::vector<std::uint8_t>& out, const T* v, std::size_t count) {
  const auto* b = reinterpret_cast<const std::uint8_t*>(v);
  out.insert(out.end(), b, b + sizeof(T) * count);
}

constexpr std::uint8_t kVersion = 1;

}  // namespace

std::vector<std::uint8_t> samples_to_bytes(const SampleSet& s) {
  std::vector<std::uint8_t> out = {'I', 'S', 'S', kVersion};
  const std::uint32_t n = static_cast<std::uint32_t>(s.size());
  const std::uint8_t has_sdf = s.sdf.size() == n && n > 0 ? 1 : 0;
  put(out, &n, 1);
  put(out, &has_sdf, 1);
  put(out, s.P.data(), 3 * static_cast<std::size_t>(n));
  put(out, s.N.data(), 3 * static_cast<std::size_t>(n));
  put(out, s.face.data(), n);
  if (has_sdf) put(out, s.sdf.data(), n);
  const std::uint64_t h = fnv1a64(out.data(), out.size());
  put(out, &h, 1);
  return out;
}

SampleSet samples_from_bytes(const std::uint8_t* data, std::size_t size) {
  auto fail = [](const char* why) { throw InputError(std::string("samples blob: ") + why); };
  if (size < 4 + 4 + 1 + 8 || std::memcmp(data, "ISS", 3) != 0) fail("not a sample blob");
  if (data[3] != kVersion) fail("unsupported version");
  std::uint32_t n;
  std::memcpy(&n, data + 4, 4);
  const bool has_sdf = data[8] != 0;
  const std::size_t need = 9 + static_cast<std::size_t>(n) * (24 + 4 + (has_sdf ? 4 : 0)) + 8;
  if (size != need) fail("truncated or wrong size");
  std::uint64_t h;
  std::memcpy(&h, data + size - 8, 8);
  if (h != fnv1a64(data, size - 8)) fail("checksum mismatch (corrupted)");
  SampleSet s;
  s.P.resize(n, 3);
  s.N.resize(n, 3);
  s.face.resize(n);
  const std::uint8_t* p = data + 9;
  std::memcpy(s.P.data(), p, 12 * static_cast<std::size_t>(n));
  p += 12 * static_cast<std::size_t>(n);
  std::memcpy(s.N.data(), p, 12 * static_cast<std::size_t>(n));
  p += 12 * static_cast<std::size_t>(n);
  std::memcpy(s.face.data(), p, 4 * static_cast<std::size_t>(n));
  p += 4 * static_cast<std::size_t>(n);
  if (has_sdf) {
    s.sdf.resize(n);
    std::memcpy(s.sdf.data(), p, 4 * static_cast<std::size_t>(n));
  }
  return s;
}

}  // namespace inspire
