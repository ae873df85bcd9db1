// What makes a library model's local signatures again from its stored samples: the settings
// they were computed with and each sample's normal sign (the outward orientation that
// compute_local_signatures found). The library stores this instead of the signatures
// themselves (blob kind "local_recipe", library/model_blobs.h): a few hundred bytes per model
// instead of about 0.9 MB, and the signatures made from it are exactly those the analysis made
// (not a lossy copy), at the cost of one pair pass over the samples when a model is first used
// (descriptors/local_signature.h, "Local signature speed" in docs/experiments/descriptors.md).
//
// Bytes (little-endian): magic "ILR", version byte (1), u8 orientation, u16 spin_bins,
// sdf_bins, dist_bins, f32 spin_extent, radius, sdf_max, attenuation, u32 N, ceil(N / 8) bytes
// of sign bits (bit i % 8 of byte i / 8 set: sample i's normal is flipped; bits past N zero),
// u64 FNV-1a of everything before it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/mesh.h"
#include "descriptors/local_signature.h"

namespace inspire {

class LocalRecipe {
 public:
  LocalRecipe() = default;
  // The recipe of signatures computed with `options` whose result had `normal_sign` (one +1 / -1
  // per sample, LocalSignatureResult::normal_sign). Throws InputError for bad options or a sign
  // other than +1 / -1.
  LocalRecipe(const LocalSignatureOptions& options, std::vector<std::int8_t> normal_sign);

  // The recipe of the signatures compute_local_signatures(samples, options) makes, without
  // making them: the normal signs come from orient_normals (the same votes, without the images;
  // all +1 with NormalOrientation::kAsGiven). For a library whose signatures were stored whole.
  // Throws InputError as compute_local_signatures does.
  static LocalRecipe of(const SampleSet& samples, const LocalSignatureOptions& options);

  bool empty() const { return sign_.empty(); }
  int size() const { return static_cast<int>(sign_.size()); }  // samples
  const LocalSignatureOptions& options() const { return options_; }
  const std::vector<std::int8_t>& normal_sign() const { return sign_; }
  // The layout of the signatures it makes (LocalSignatures::layout()).
  LocalSignatures::Layout layout() const;

  // The local signatures of `samples` (the samples the recipe was made for: same count, with
  // SDF): equal, row for row, to compute_local_signatures(samples, options()).signatures, without
  // the orientation votes. `threads` as in LocalSignatureOptions. Throws InputError when the
  // sample count differs or the samples are unusable.
  LocalSignatures make(const SampleSet& samples, int threads = 1) const;

  std::vector<std::uint8_t> to_bytes() const;
  // Throws InputError naming the problem for a truncated, corrupted, wrong-version or
  // inconsistent blob.
  static LocalRecipe from_bytes(const std::uint8_t* data, std::size_t size);
  static LocalRecipe from_bytes(const std::vector<std::uint8_t>& b) { return from_bytes(b.data(), b.size()); }

 private:
  LocalSignatureOptions options_;
  std::vector<std::int8_t> sign_;
};

}  // namespace inspire
