// `inspire index --shard K/N` and `inspire library merge` end to end: the merge of 4 shard
// libraries of a small folder is the one-machine index of that folder (the same models, the
// same blobs byte for byte, the same search and suggestion pages), and bad flags or libraries
// give one-line errors without writing anything.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "cli_util.h"
#include "library/library_index.h"
#include "library/store.h"

namespace fs = std::filesystem;
using inspire::test::RunResult;

namespace {

RunResult run(const std::string& args) {
  return inspire::test::run_inspire_in(inspire::test::process_dir("inspire_shard_merge_cli_test"), args);
}

bool one_line_error(const RunResult& r) {
  return r.code != 0 && r.err.rfind("inspire: error: ", 0) == 0 && r.err.find('\n') == r.err.size() - 1;
}

// A page without what differs between two libraries of the same models: ids, times, the
// library's name.
nlohmann::json page(const std::string& out) {
  nlohmann::json j = nlohmann::json::parse(out);
  std::function<void(nlohmann::json&)> strip = [&](nlohmann::json& v) {
    if (v.is_object()) {
      for (const char* k : {"id", "model_id", "seconds", "scan_ms", "library"}) v.erase(k);
      for (auto& [k, x] : v.items()) strip(x);
    } else if (v.is_array()) {
      for (auto& x : v) strip(x);
    }
  };
  strip(j);
  return j;
}

class ShardMergeCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = inspire::test::process_dir("inspire_shard_merge_cli_test") / "suite";
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    ASSERT_EQ(run("generate-library --out " + (dir_ / "models").string() + " --per-class 2").code, 0);
  }
  static fs::path dir_;
};
fs::path ShardMergeCli::dir_;

}  // namespace

TEST_F(ShardMergeCli, MergedShardsEqualTheOneMachineIndex) {
  const std::string models = (dir_ / "models").string();
  const fs::path one = dir_ / "one.inspire", merged = dir_ / "merged.inspire";
  RunResult r = run("index " + models + " --library " + one.string() + " --samples 500 -q --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const int total = nlohmann::json::parse(r.out)["added"];
  ASSERT_GT(total, 8);
  std::string inputs;
  int sum = 0, nonempty = 0;
  for (int k = 0; k < 4; ++k) {
    const fs::path s = dir_ / ("shard" + std::to_string(k) + ".inspire");
    r = run("index " + models + " --library " + s.string() + " --samples 500 -q --json --shard " + std::to_string(k) + "/4");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["shard"]["index"], k);
    EXPECT_EQ(j["added"].get<int>() + j["shard"]["other_shards"].get<int>(), total);
    sum += j["added"].get<int>();
    nonempty += j["added"].get<int>() > 0;
    inputs += " " + s.string();
  }
  EXPECT_EQ(sum, total);   // every file in exactly one shard
  EXPECT_GE(nonempty, 3);  // and the work spread
  r = run("library merge" + inputs + " --library " + merged.string() + " -q --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto mj = nlohmann::json::parse(r.out);
  EXPECT_EQ(mj["models"], total);
  EXPECT_TRUE(mj["conflicts"].empty());

  {  // Same model set, same records and blobs byte for byte but for ids and times.
    const auto a = inspire::LibraryStore::open(one, inspire::OpenMode::kReadOnly);
    const auto b = inspire::LibraryStore::open(merged, inspire::OpenMode::kReadOnly);
    ASSERT_EQ(a.model_count(), b.model_count());
    for (const inspire::ModelRecord& m : a.models()) {
      const auto o = b.find_by_path(m.path);
      ASSERT_TRUE(o) << m.path;
      EXPECT_EQ(o->hash, m.hash);
      EXPECT_EQ(o->faces, m.faces);
      EXPECT_EQ(o->transform.scale, m.transform.scale);
      EXPECT_EQ(a.get_blobs(m.id), b.get_blobs(o->id)) << m.path;
    }
    EXPECT_EQ(a.meta_all(), b.meta_all());
    EXPECT_TRUE(inspire::LibraryIndex::load(b).graph_stored());
  }
  // The same pages.
  std::set<std::string> queried;
  for (const auto& e : fs::recursive_directory_iterator(dir_ / "models")) {
    if (!e.is_regular_file() || e.path().extension() != ".off") continue;
    const std::string cls = e.path().parent_path().filename().string();
    if (queried.count(cls) || queried.size() >= 3) continue;
    queried.insert(cls);
    const std::string q = e.path().string();
    const RunResult sa = run("search " + q + " --library " + one.string() + " --json");
    const RunResult sb = run("search " + q + " --library " + merged.string() + " --json");
    ASSERT_EQ(sa.code, 0) << sa.err;
    ASSERT_EQ(sb.code, 0) << sb.err;
    EXPECT_EQ(page(sa.out), page(sb.out)) << q;
    EXPECT_EQ(sb.err.find("re-ranking graph built"), std::string::npos) << sb.err;  // read, not built
    const RunResult ga = run("suggest " + q + " --library " + one.string() + " --json");
    const RunResult gb = run("suggest " + q + " --library " + merged.string() + " --json");
    ASSERT_EQ(ga.code, 0) << ga.err;
    ASSERT_EQ(gb.code, 0) << gb.err;
    EXPECT_FALSE(page(ga.out)["suggestions"].empty());
    EXPECT_EQ(page(ga.out), page(gb.out)) << q;
  }
  EXPECT_EQ(queried.size(), 3u);
}

TEST_F(ShardMergeCli, BadShardsAndMergesAreOneLineErrorsThatWriteNothing) {
  const std::string models = (dir_ / "models").string();
  const fs::path lib = dir_ / "bad.inspire";
  for (const char* bad : {"4/4", "1/0", "x", "-1/2", "1/2/3"}) {
    const RunResult r = run("index " + models + " --library " + lib.string() + " -q --shard " + bad);
    EXPECT_TRUE(one_line_error(r)) << bad << ": " << r.err;
    EXPECT_NE(r.err.find("--shard"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(fs::exists(lib));
  // Libraries of other analysis settings are not merged.
  const fs::path a = dir_ / "a500.inspire", b = dir_ / "b400.inspire", out = dir_ / "ab.inspire";
  ASSERT_EQ(run("index " + models + " --library " + a.string() + " --samples 500 -q --shard 0/4").code, 0);
  ASSERT_EQ(run("index " + models + " --library " + b.string() + " --samples 400 -q --shard 1/4").code, 0);
  RunResult r = run("library merge " + a.string() + " " + b.string() + " --library " + out.string());
  EXPECT_TRUE(one_line_error(r)) << r.err;
  EXPECT_NE(r.err.find("different analysis settings"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = run("library merge " + a.string() + " " + (dir_ / "missing.inspire").string() + " --library " + out.string());
  EXPECT_TRUE(one_line_error(r)) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = run("library merge " + a.string());
  EXPECT_NE(r.code, 0);
  // A path in two inputs: the newer copy is kept, and the merge says so.
  const fs::path a2 = dir_ / "a500-again.inspire";
  ASSERT_EQ(run("index " + models + " --library " + a2.string() + " --samples 500 -q --shard 0/4").code, 0);
  r = run("library merge " + a.string() + " " + a2.string() + " --library " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("kept"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("same content"), std::string::npos) << r.out;
}
