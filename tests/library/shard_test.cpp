// Shards of an index run: a strict K/N, a stable assignment by path that does not depend on
// the other files, and shard libraries that together hold every file exactly once.
#include "library/shard.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <set>

#include "core/error.h"
#include "io/export_mesh.h"
#include "library/indexer.h"
#include "library/store.h"
#include "test_util.h"

using namespace inspire;
namespace fs = std::filesystem;

TEST(Shard, ParsesKOfNAndRefusesEverythingElse) {
  const ShardSpec s = parse_shard("3/8");
  EXPECT_EQ(s.index, 3);
  EXPECT_EQ(s.count, 8);
  EXPECT_TRUE(s.sharded());
  EXPECT_EQ(parse_shard("0/1").count, 1);
  EXPECT_FALSE(ShardSpec{}.sharded());
  for (const char* bad : {"", "3", "4/4", "5/4", "-1/4", "1/-4", "1/0", "0/0", "a/b", "1/4/2", " 1/4", "1 /4", "1/4 ",
                          "+1/4", "1.0/4", "/4", "1/", "1/1000001", "9999999999/3"}) {
    try {
      parse_shard(bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.find('\n'), std::string::npos);
      EXPECT_NE(m.find("--shard"), std::string::npos) << m;
    }
  }
}

TEST(Shard, AssignmentIsAStableFunctionOfTheNormalizedAbsolutePath) {
  // FNV-1a 64 of the bytes: fixed across builds, runs and machines.
  EXPECT_EQ(shard_hash("/data/Airplane/61.off"), shard_hash("/data/./Airplane/../Airplane/61.off"));
  {
    // The empty string's FNV-1a 64 is the offset basis; "/" hashes to basis ^ '/' times the prime.
    const std::uint64_t expect = (0xcbf29ce484222325ull ^ static_cast<std::uint64_t>('/')) * 0x100000001b3ull;
    EXPECT_EQ(shard_hash("/"), expect);
  }
  const fs::path cwd = fs::current_path();
  EXPECT_EQ(shard_of("rel/x.obj", 7), shard_of(cwd / "rel" / "x.obj", 7));
  // Every path is in exactly one shard, and the shards are all used.
  std::vector<int> count(5, 0);
  for (int i = 0; i < 1000; ++i) {
    const fs::path p = "/lib/class" + std::to_string(i % 13) + "/" + std::to_string(i) + ".obj";
    int in = 0;
    for (int k = 0; k < 5; ++k) in += in_shard(p, {k, 5});
    EXPECT_EQ(in, 1);
    ++count[static_cast<std::size_t>(shard_of(p, 5))];
    EXPECT_TRUE(in_shard(p, {}));
  }
  for (int c : count) EXPECT_GT(c, 120);  // 200 expected each
}

TEST(Shard, ShardLibrariesHoldEveryFileOnceAndRerunsStayPut) {
  const fs::path dir = fs::temp_directory_path() / ("inspire_shard_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "data" / "Box");
  for (int i = 0; i < 7; ++i) {
    const Mesh m = test::make_box(Vec3(0, 0, 0), Vec3(1.0f + 0.3f * static_cast<float>(i), 1, 0.5f));
    export_meshes({{"box", &m}}, dir / "data" / "Box" / ("b" + std::to_string(i) + ".obj"));
  }
  IndexOptions o;
  o.threads = 2;
  o.analyze.sampling.count = 300;
  o.analyze.library_stages = false;
  std::multiset<std::string> all;
  int other_total = 0;
  for (int k = 0; k < 3; ++k) {
    o.shard = {k, 3};
    const fs::path lib = dir / ("s" + std::to_string(k) + ".inspire");
    const IndexResult r = index_library({dir / "data"}, lib, o);
    EXPECT_EQ(r.failed, 0);
    EXPECT_EQ(r.added + r.other_shards, 7);
    other_total += r.other_shards;
    const LibraryStore s = LibraryStore::open(lib, OpenMode::kReadOnly);
    for (const ModelRecord& m : s.models()) {
      EXPECT_EQ(shard_of(m.path, 3), k);
      all.insert(m.path);
    }
    // A rerun of the same shard finds its files unchanged and touches no other.
    const IndexResult again = index_library({dir / "data"}, lib, o);
    EXPECT_EQ(again.unchanged, r.added);
    EXPECT_EQ(again.added, 0);
  }
  EXPECT_EQ(all.size(), 7u);
  EXPECT_EQ(std::set<std::string>(all.begin(), all.end()).size(), 7u);
  EXPECT_EQ(other_total, 14);
  fs::remove_all(dir);
}
