#include "library/file_hash.h"

#include <bit>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <system_error>
#include <vector>

#include "core/error.h"

namespace inspire {
namespace {

// XXH64 written from its published specification (Collet, xxHash, XXH64 algorithm).
constexpr std::uint64_t kP1 = 0x9E3779B185EBCA87ULL;
constexpr std::uint64_t kP2 = 0xC2B2AE3D27D4EB4FULL;
constexpr std::uint64_t kP3 = 0x165667B19E3779F9ULL;
constexpr std::uint64_t kP4 = 0x85EBCA77C2B2AE63ULL;
constexpr std::uint64_t kP5 = 0x27D4EB2F165667C5ULL;
constexpr std::size_t kStripe = 32;

inline std::uint64_t read64(const unsigned char* p) {
  std::uint64_t v;
  std::memcpy(&v, p, 8);
  if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap64(v);
  return v;
}
inline std::uint32_t read32(const unsigned char* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap32(v);
  return v;
}
inline std::uint64_t round(std::uint64_t acc, std::uint64_t input) {
  acc += input * kP2;
  acc = std::rotl(acc, 31);
  return acc * kP1;
}
inline std::uint64_t merge_round(std::uint64_t acc, std::uint64_t v) {
  acc ^= round(0, v);
  return acc * kP1 + kP4;
}

// Streaming state: whole stripes go through consume_stripes(); the caller keeps the last
// partial stripe and hands it to finish().
class Xxh64State {
 public:
  explicit Xxh64State(std::uint64_t seed)
      : v_{seed + kP1 + kP2, seed + kP2, seed, seed - kP1}, seed_(seed) {}

  // `n` must be a multiple of kStripe.
  void consume_stripes(const unsigned char* p, std::size_t n) {
    std::uint64_t v1 = v_[0], v2 = v_[1], v3 = v_[2], v4 = v_[3];
    for (const unsigned char* end = p + n; p < end; p += kStripe) {
      v1 = round(v1, read64(p));
      v2 = round(v2, read64(p + 8));
      v3 = round(v3, read64(p + 16));
      v4 = round(v4, read64(p + 24));
    }
    v_[0] = v1, v_[1] = v2, v_[2] = v3, v_[3] = v4;
    total_ += n;
  }

  // `tail` holds the final n < kStripe bytes.
  std::uint64_t finish(const unsigned char* tail, std::size_t n) const {
    std::uint64_t h;
    if (total_ >= kStripe) {
      h = std::rotl(v_[0], 1) + std::rotl(v_[1], 7) + std::rotl(v_[2], 12) +
          std::rotl(v_[3], 18);
      for (std::uint64_t v : v_) h = merge_round(h, v);
    } else {
      h = seed_ + kP5;
    }
    h += total_ + n;
    const unsigned char* p = tail;
    const unsigned char* end = tail + n;
    for (; p + 8 <= end; p += 8) {
      h ^= round(0, read64(p));
      h = std::rotl(h, 27) * kP1 + kP4;
    }
    if (p + 4 <= end) {
      h ^= static_cast<std::uint64_t>(read32(p)) * kP1;
      h = std::rotl(h, 23) * kP2 + kP3;
      p += 4;
    }
    for (; p < end; ++p) {
      h ^= static_cast<std::uint64_t>(*p) * kP5;
      h = std::rotl(h, 11) * kP1;
    }
    h ^= h >> 33;
    h *= kP2;
    h ^= h >> 29;
    h *= kP3;
    h ^= h >> 32;
    return h;
  }

 private:
  std::uint64_t v_[4];
  std::uint64_t seed_;
  std::uint64_t total_ = 0;
};

std::string to_hex(std::uint64_t h) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace

std::uint64_t xxh64(const void* data, std::size_t size, std::uint64_t seed) {
  const auto* p = static_cast<const unsigned char*>(data);
  Xxh64State st(seed);
  const std::size_t whole = size - size % kStripe;
  st.consume_stripes(p, whole);
  return st.finish(p + whole, size - whole);
}

std::string hash_bytes(const void* data, std::size_t size) { return to_hex(xxh64(data, size)); }

std::string file_hash(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError("cannot hash '" + path.string() + "': it is a directory, not a file");
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!f)
    throw InputError("cannot read '" + path.string() + "': " + std::strerror(errno));
  constexpr std::size_t kChunk = std::size_t{1} << 20;  // a multiple of kStripe
  std::vector<unsigned char> buf(kChunk);
  Xxh64State st(0);
  std::size_t have = 0;  // bytes in buf not yet consumed (fewer than kStripe after a pass)
  for (;;) {
    const std::size_t got = std::fread(buf.data() + have, 1, kChunk - have, f.get());
    have += got;
    if (got == 0) {
      if (std::ferror(f.get()))
        throw InputError("cannot read '" + path.string() + "': " + std::strerror(errno));
      break;
    }
    const std::size_t whole = have - have % kStripe;
    st.consume_stripes(buf.data(), whole);
    std::memmove(buf.data(), buf.data() + whole, have - whole);
    have -= whole;
  }
  return to_hex(st.finish(buf.data(), have));
}

}  // namespace inspire
