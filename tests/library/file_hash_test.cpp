#include "library/file_hash.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "core/error.h"

namespace fs = std::filesystem;
using inspire::file_hash;
using inspire::hash_bytes;
using inspire::InputError;

namespace {

class FileHashTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("inspire_file_hash_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::vector<unsigned char>& bytes) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    return p;
  }
  fs::path dir_;
};

std::vector<unsigned char> random_bytes(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<unsigned char> v(n);
  for (auto& b : v) b = static_cast<unsigned char>(rng());
  return v;
}

// 256 byte values 0..255, repeated 41 times (10496 bytes: many stripes plus a tail).
std::vector<unsigned char> ramp() {
  std::vector<unsigned char> v;
  for (int r = 0; r < 41; ++r)
    for (int i = 0; i < 256; ++i) v.push_back(static_cast<unsigned char>(i));
  return v;
}

}  // namespace

// Reference values computed with the system's libxxhash (XXH64, seed 0).
TEST(Xxh64, MatchesReferenceVectors) {
  EXPECT_EQ(hash_bytes("", 0), "ef46db3751d8e999");
  EXPECT_EQ(hash_bytes("a", 1), "d24ec4f1a98c6e5b");
  EXPECT_EQ(hash_bytes("abc", 3), "44bc2cf5ad770999");
  const std::string s62 = "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ";
  EXPECT_EQ(hash_bytes(s62.data(), s62.size()), "7639d419de614eed");
  const auto r = ramp();
  EXPECT_EQ(hash_bytes(r.data(), r.size()), "02eabcb0bce4891a");
  EXPECT_EQ(inspire::xxh64("", 0), 0xef46db3751d8e999ULL);
}

TEST_F(FileHashTest, FileEqualsMemoryAcrossChunkBoundaries) {
  const std::size_t mib = std::size_t{1} << 20;
  const std::size_t sizes[] = {0, 1, 7, 31, 32, 33, 63, 64, 65, mib - 1, mib, mib + 1,
                               mib + 31, 3 * mib + 17};
  unsigned seed = 1;
  for (std::size_t n : sizes) {
    const auto bytes = random_bytes(n, seed++);
    const fs::path p = write("f" + std::to_string(n), bytes);
    const std::string h = file_hash(p);
    EXPECT_EQ(h.size(), 16u);
    EXPECT_EQ(h, hash_bytes(bytes.data(), bytes.size())) << "size " << n;
  }
  const auto r = ramp();
  EXPECT_EQ(file_hash(write("ramp", r)), "02eabcb0bce4891a");
}

TEST_F(FileHashTest, AnyChangedByteChangesTheHash) {
  auto bytes = random_bytes(100000, 42);
  const std::string h0 = file_hash(write("a", bytes));
  EXPECT_EQ(file_hash(write("a_copy", bytes)), h0);  // same bytes, other name: same hash
  for (std::size_t pos : {std::size_t{0}, std::size_t{31}, std::size_t{50000},
                          bytes.size() - 1}) {
    auto changed = bytes;
    changed[pos] ^= 1;
    EXPECT_NE(file_hash(write("b", changed)), h0) << "flip at " << pos;
  }
  bytes.push_back(0);  // appended zero byte
  EXPECT_NE(file_hash(write("c", bytes)), h0);
}

TEST_F(FileHashTest, MissingFileOrDirectoryThrowsNamingIt) {
  const fs::path missing = dir_ / "no_such_model.off";
  try {
    file_hash(missing);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos) << e.what();
  }
  try {
    file_hash(dir_);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("directory"), std::string::npos) << e.what();
  }
}
