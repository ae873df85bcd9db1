// LocalRecipe: the stored form of a library model's local signatures. What it makes from the
// samples is exactly what the analysis made (rows, hence every correspondence and ranking); its
// bytes round-trip; a damaged blob is a clear error, never a crash.
#include "descriptors/local_recipe.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "core/error.h"
#include "sdf_samples.h"
#include "test_util.h"

namespace inspire {
namespace {

// A box and a sphere side by side in the unit cube, with the real SDF step; a third of the
// normals flipped (a polygon soup), so the recipe's signs matter.
SampleSet soup_samples(int n, std::uint64_t seed) {
  const Mesh m = test::merge(test::make_box(Vec3(0.05f, 0.3f, 0.3f), Vec3(0.45f, 0.7f, 0.7f)),
                             test::make_sphere(Vec3(0.75f, 0.5f, 0.5f), 0.2f, 3));
  SampleSet s = test::sdf_samples(m, n, seed);
  std::mt19937_64 rng(seed);
  for (int i = 0; i < s.size(); ++i)
    if (rng() % 3 == 0) s.N.row(i) = -s.N.row(i);
  return s;
}

bool same_rows(const LocalSignatures& a, const LocalSignatures& b) {
  if (a.size() != b.size() || !a.compatible(b) || a.stride() != b.stride()) return false;
  for (int i = 0; i < a.size(); ++i)
    if (std::memcmp(a.row(i), b.row(i), a.stride() * sizeof(std::uint16_t)) != 0) return false;
  return true;
}

TEST(LocalRecipe, MakesExactlyTheSignaturesOfTheAnalysis) {
  const SampleSet s = soup_samples(400, 7);
  LocalSignatureOptions o;
  o.threads = 1;
  const LocalSignatureResult direct = compute_local_signatures(s, o);
  int flipped = 0;
  for (std::int8_t v : direct.normal_sign) flipped += v < 0;
  ASSERT_GT(flipped, 0);  // the signs are exercised
  const LocalRecipe recipe(o, direct.normal_sign);
  EXPECT_TRUE(same_rows(recipe.make(s), direct.signatures));
  EXPECT_TRUE(same_rows(recipe.make(s, 2), direct.signatures));  // threads change nothing
  EXPECT_EQ(recipe.layout(), direct.signatures.layout());
  // So every model sample's best query sample agrees.
  const LocalSignatures made = recipe.make(s);
  const SampleSet other = soup_samples(200, 11);
  const LocalSignatures q = compute_local_signatures(other, o).signatures;
  auto best = [&](const LocalSignatures& m, int i) {
    int bj = 0;
    for (int j = 1; j < q.size(); ++j)
      if (correspondence(m, i, q, j) > correspondence(m, i, q, bj)) bj = j;
    return bj;
  };
  for (int i = 0; i < made.size(); i += 37) EXPECT_EQ(best(made, i), best(direct.signatures, i)) << i;
}

TEST(LocalRecipe, OfFindsTheSameSignsWithoutTheImages) {
  const SampleSet s = soup_samples(300, 3);
  LocalSignatureOptions o;
  o.threads = 1;
  const LocalSignatureResult direct = compute_local_signatures(s, o);
  const LocalRecipe of = LocalRecipe::of(s, o);
  EXPECT_EQ(of.normal_sign(), direct.normal_sign);
  EXPECT_EQ(of.to_bytes(), LocalRecipe(o, direct.normal_sign).to_bytes());
  o.orientation = NormalOrientation::kAsGiven;
  const LocalRecipe given = LocalRecipe::of(s, o);
  for (std::int8_t v : given.normal_sign()) EXPECT_EQ(v, 1);
  EXPECT_TRUE(same_rows(given.make(s), compute_local_signatures(s, o).signatures));
}

TEST(LocalRecipe, BytesRoundTripAndAreSmall) {
  LocalSignatureOptions o;
  o.radius = 0.2f;
  o.sdf_bins = 8;
  std::mt19937 rng(5);
  for (int n : {1, 7, 8, 9, 3000}) {
    std::vector<std::int8_t> sign(static_cast<std::size_t>(n));
    for (auto& v : sign) v = rng() % 2 ? 1 : -1;
    const LocalRecipe r(o, sign);
    const std::vector<std::uint8_t> b = r.to_bytes();
    EXPECT_LE(b.size(), 40u + static_cast<std::size_t>(n + 7) / 8);  // 3000 samples: about 410 bytes
    const LocalRecipe back = LocalRecipe::from_bytes(b);
    EXPECT_EQ(back.normal_sign(), sign);
    EXPECT_EQ(back.layout(), r.layout());
    EXPECT_EQ(back.options().orientation, o.orientation);
    EXPECT_EQ(back.to_bytes(), b);
  }
}

TEST(LocalRecipe, DamagedBytesAreClearErrors) {
  std::vector<std::int8_t> sign(21, 1);
  sign[3] = sign[20] = -1;
  const std::vector<std::uint8_t> good = LocalRecipe(LocalSignatureOptions{}, sign).to_bytes();
  // Every truncation, and every single flipped bit, is refused with a message.
  for (std::size_t len = 0; len < good.size(); ++len) {
    try {
      LocalRecipe::from_bytes(good.data(), len);
      ADD_FAILURE() << "accepted a blob cut to " << len << " bytes";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("local signature recipe"), std::string::npos) << e.what();
    }
  }
  for (std::size_t at = 0; at < good.size(); ++at)
    for (int bit = 0; bit < 8; ++bit) {
      std::vector<std::uint8_t> bad = good;
      bad[at] ^= static_cast<std::uint8_t>(1u << bit);
      EXPECT_THROW(LocalRecipe::from_bytes(bad), InputError) << at << ":" << bit;
    }
  EXPECT_THROW(LocalRecipe::from_bytes(nullptr, 10), InputError);
  EXPECT_THROW(LocalRecipe::from_bytes(std::vector<std::uint8_t>(500, 0)), InputError);
  // Bad contents behind a valid checksum: refused by what they say.
  auto with_checksum = [](std::vector<std::uint8_t> b) {
    b.resize(b.size() - 8);
    std::uint64_t h = 1469598103934665603ull;
    for (std::uint8_t c : b) {
      h ^= c;
      h *= 1099511628211ull;
    }
    for (int k = 0; k < 8; ++k) b.push_back(static_cast<std::uint8_t>(h >> (8 * k)));
    return b;
  };
  std::vector<std::uint8_t> past = good;
  past[past.size() - 9] |= 0x80;  // a sign bit for sample 23 of 21
  EXPECT_THROW(LocalRecipe::from_bytes(with_checksum(past)), InputError);
  std::vector<std::uint8_t> bins = good;
  bins[5] = 3;  // spin bins 3: not a power of two
  EXPECT_THROW(LocalRecipe::from_bytes(with_checksum(bins)), InputError);
  std::vector<std::uint8_t> version = good;
  version[3] = 9;
  EXPECT_THROW(LocalRecipe::from_bytes(with_checksum(version)), InputError);
  std::vector<std::uint8_t> count = good;
  count[27] = 200;  // sample count 200 with signs for 21
  EXPECT_THROW(LocalRecipe::from_bytes(with_checksum(count)), InputError);
}

TEST(LocalRecipe, RefusesBadOptionsSignsAndOtherSamples) {
  LocalSignatureOptions bad;
  bad.spin_bins = 12;
  EXPECT_THROW(LocalRecipe(bad, {1, 1}), InputError);
  EXPECT_THROW(LocalRecipe(LocalSignatureOptions{}, {1, 0}), InputError);
  const SampleSet s = soup_samples(50, 2);
  const LocalRecipe r(LocalSignatureOptions{}, std::vector<std::int8_t>(49, 1));
  try {
    r.make(s);
    ADD_FAILURE() << "made signatures for other samples";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("49"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace inspire
