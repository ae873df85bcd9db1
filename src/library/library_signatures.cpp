#include "library/library_signatures.h"

#include <bit>
#include <cstring>
#include <unordered_map>

#include "core/error.h"
#include "library/model_blobs.h"

namespace inspire {

std::uint64_t signature_checksum(const std::uint8_t* data, std::size_t size) {
  // Word-at-a-time multiply-rotate mixing, then a final avalanche (splitmix64's).
  std::uint64_t h = 0x9E3779B97F4A7C15ull ^ size;
  std::size_t i = 0;
  for (; i + 8 <= size; i += 8) {
    std::uint64_t w = 0;
    std::memcpy(&w, data + i, 8);
    if constexpr (std::endian::native == std::endian::big) w = __builtin_bswap64(w);
    h = std::rotl(h ^ (w * 0xBF58476D1CE4E5B9ull), 29) * 0x94D049BB133111EBull;
  }
  std::uint64_t tail = 0;
  for (std::size_t k = 0; i + k < size; ++k) tail |= std::uint64_t{data[i + k]} << (8 * k);
  h = std::rotl(h ^ (tail * 0xBF58476D1CE4E5B9ull), 29) * 0x94D049BB133111EBull;
  h ^= h >> 30;
  h *= 0xBF58476D1CE4E5B9ull;
  h ^= h >> 27;
  h *= 0x94D049BB133111EBull;
  return h ^ (h >> 31);
}

LibrarySignatures read_library_signatures(const LibraryStore& store,
                                          const std::function<bool(const ModelRecord&)>& keep) {
  std::vector<ModelRecord> all = store.models();
  std::unordered_map<std::int64_t, std::size_t> pos;
  for (std::size_t i = 0; i < all.size(); ++i) pos[all[i].id] = i;
  std::vector<Signature> d3(all.size()), d2(all.size());
  std::vector<Panorama> panorama(all.size());
  std::vector<std::uint64_t> sums(all.size(), 0), panorama_sums(all.size(), 0);
  std::vector<std::string> damage(all.size());  // per model: what failed its check, if anything
  auto read = [&]<class T>(const char* kind, std::vector<T>& out, std::vector<std::uint64_t>* checksums) {
    store.for_each_blob(kind, [&](std::int64_t id, const std::uint8_t* data, std::size_t size) {
      auto it = pos.find(id);
      if (it == pos.end()) return;
      try {
        out[it->second] = T::from_bytes(data, size);
        if (checksums) (*checksums)[it->second] = signature_checksum(data, size);
      } catch (const InputError& e) {
        if (damage[it->second].empty())
          damage[it->second] = store.path().string() + ": model " + all[it->second].path + ": damaged " + kind +
                               " signature (" + e.what() + "); passed over (`inspire index` on the library makes it again)";
      }
    });
  };
  read(kBlobD3, d3, &sums);
  read(kBlobD2, d2, nullptr);
  read(kBlobPanorama, panorama, &panorama_sums);
  LibrarySignatures out;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (!damage[i].empty()) {
      out.damaged.push_back({all[i].path, damage[i]});
      continue;
    }
    if (d3[i].empty() || d2[i].empty()) continue;  // not analyzed (yet)
    if (keep && !keep(all[i])) continue;
    out.records.push_back(std::move(all[i]));
    out.d3.push_back(std::move(d3[i]));
    out.d2.push_back(std::move(d2[i]));
    out.panorama.push_back(std::move(panorama[i]));
    out.d3_checksums.push_back(panorama_sums[i] == 0 ? sums[i] : sums[i] ^ std::rotl(panorama_sums[i] * 0x9E3779B97F4A7C15ull, 17));
  }
  return out;
}

}  // namespace inspire
