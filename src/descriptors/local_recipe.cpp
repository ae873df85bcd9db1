#include "descriptors/local_recipe.h"

#include <cstring>
#include <string>

#include "core/error.h"
#include "core/fnv1a.h"

namespace inspire {

namespace {

constexpr char kMagic[3] = {'I', 'L', 'R'};
constexpr std::uint8_t kVersion = 1;
constexpr std::uint32_t kMaxSamples = 10'000'000;

template <class T>
void put(std::vector<std::uint8_t>& out, T v) {
  std::uint8_t b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out.insert(out.end(), b, b + sizeof(T));
}

template <class T>
T get(const std::uint8_t* data, std::size_t& pos) {
  T v;
  std::memcpy(&v, data + pos, sizeof(T));
  pos += sizeof(T);
  return v;
}

[[noreturn]] void bad(const std::string& why) { throw InputError("local signature recipe: " + why); }

void check(const LocalSignatureOptions& o) {
  if (o.orientation != NormalOrientation::kAsGiven && o.orientation != NormalOrientation::kAuto)
    bad("unknown normal orientation " + std::to_string(static_cast<int>(o.orientation)));
  try {
    LocalSignatures(LocalSignatures::Layout{o.spin_bins, o.sdf_bins, o.dist_bins, o.spin_extent, o.radius, o.sdf_max,
                                            o.attenuation},
                    0);
  } catch (const InputError& e) {
    bad(e.what());
  }
}

// Header: magic, version, orientation, three u16 bin counts, four f32, u32 N.
constexpr std::size_t kHeader = 3 + 1 + 1 + 3 * 2 + 4 * 4 + 4;

}  // namespace

LocalRecipe::LocalRecipe(const LocalSignatureOptions& options, std::vector<std::int8_t> normal_sign)
    : options_(options), sign_(std::move(normal_sign)) {
  options_.threads = 0;  // not a property of the signatures
  check(options_);
  if (sign_.size() > kMaxSamples) bad("too many samples (" + std::to_string(sign_.size()) + ")");
  for (std::int8_t s : sign_)
    if (s != 1 && s != -1) bad("a normal sign is " + std::to_string(s) + ", not +1 or -1");
}

LocalRecipe LocalRecipe::of(const SampleSet& samples, const LocalSignatureOptions& options) {
  check(options);
  if (options.orientation == NormalOrientation::kAsGiven)
    return LocalRecipe(options, std::vector<std::int8_t>(static_cast<std::size_t>(samples.size()), 1));
  return LocalRecipe(options, orient_normals(samples, options.threads));
}

LocalSignatures::Layout LocalRecipe::layout() const {
  const LocalSignatureOptions& o = options_;
  return {o.spin_bins, o.sdf_bins, o.dist_bins, o.spin_extent, o.radius, o.sdf_max, o.attenuation};
}

LocalSignatures LocalRecipe::make(const SampleSet& samples, int threads) const {
  if (samples.size() != size())
    bad("made for " + std::to_string(size()) + " samples, the model has " + std::to_string(samples.size()));
  LocalSignatureOptions o = options_;
  o.orientation = NormalOrientation::kAsGiven;  // the signs found at analysis time, applied below
  o.threads = threads;
  LocalSignatures s = compute_local_signatures(samples, o).signatures;
  for (int i = 0; i < s.size(); ++i)
    if (sign_[static_cast<std::size_t>(i)] < 0) s.flip_spin(i);
  return s;
}

std::vector<std::uint8_t> LocalRecipe::to_bytes() const {
  std::vector<std::uint8_t> out(kMagic, kMagic + 3);
  out.reserve(kHeader + sign_.size() / 8 + 9);
  const LocalSignatureOptions& o = options_;
  put<std::uint8_t>(out, kVersion);
  put<std::uint8_t>(out, static_cast<std::uint8_t>(o.orientation));
  for (int bins : {o.spin_bins, o.sdf_bins, o.dist_bins}) put<std::uint16_t>(out, static_cast<std::uint16_t>(bins));
  for (float v : {o.spin_extent, o.radius, o.sdf_max, o.attenuation}) put<float>(out, v);
  put<std::uint32_t>(out, static_cast<std::uint32_t>(sign_.size()));
  const std::size_t at = out.size();
  out.resize(at + (sign_.size() + 7) / 8, 0);
  for (std::size_t i = 0; i < sign_.size(); ++i)
    if (sign_[i] < 0) out[at + i / 8] |= static_cast<std::uint8_t>(1u << (i % 8));
  put<std::uint64_t>(out, fnv1a64(out.data(), out.size()));
  return out;
}

LocalRecipe LocalRecipe::from_bytes(const std::uint8_t* data, std::size_t size) {
  if (data == nullptr && size > 0) bad("null data");
  if (size < kHeader + 8) bad("truncated (" + std::to_string(size) + " bytes, at least " + std::to_string(kHeader + 8) + " needed)");
  if (std::memcmp(data, kMagic, 3) != 0) bad("bad magic (not a local signature recipe)");
  std::uint64_t stored;
  std::memcpy(&stored, data + size - 8, 8);
  if (fnv1a64(data, size - 8) != stored) bad("checksum mismatch (corrupted)");
  std::size_t pos = 3;
  const auto version = get<std::uint8_t>(data, pos);
  if (version != kVersion) bad("unsupported version " + std::to_string(version));
  LocalSignatureOptions o;
  o.orientation = static_cast<NormalOrientation>(get<std::uint8_t>(data, pos));
  o.spin_bins = get<std::uint16_t>(data, pos);
  o.sdf_bins = get<std::uint16_t>(data, pos);
  o.dist_bins = get<std::uint16_t>(data, pos);
  o.spin_extent = get<float>(data, pos);
  o.radius = get<float>(data, pos);
  o.sdf_max = get<float>(data, pos);
  o.attenuation = get<float>(data, pos);
  const auto n = get<std::uint32_t>(data, pos);
  if (n > kMaxSamples) bad("implausible sample count " + std::to_string(n));
  const std::size_t bytes = (static_cast<std::size_t>(n) + 7) / 8;
  if (size - 8 - pos != bytes)
    bad(std::to_string(size - 8 - pos) + " bytes of signs for " + std::to_string(n) + " samples (" + std::to_string(bytes) + " expected)");
  std::vector<std::int8_t> sign(n, 1);
  for (std::uint32_t i = 0; i < n; ++i)
    if (data[pos + i / 8] & (1u << (i % 8))) sign[i] = -1;
  if (n % 8 != 0 && (data[pos + bytes - 1] >> (n % 8)) != 0) bad("sign bits set past the last sample");
  return LocalRecipe(o, std::move(sign));
}

}  // namespace inspire
