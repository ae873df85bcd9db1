// Merging libraries: every model with all its blobs byte for byte, failures and settings
// kept; a path in two inputs keeps the newer copy and says so; inputs of other analysis
// settings, an input given twice or an output in the way are refused and nothing is written;
// the merged library carries the re-ranking graph over all its models.
#include "library/merge.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "cli/cli_util.h"
#include "core/error.h"
#include "library/library_index.h"
#include "library/model_blobs.h"
#include "library/store.h"

using namespace inspire;
namespace fs = std::filesystem;

namespace {

Signature random_signature(std::mt19937& rng) {
  std::gamma_distribution<float> g(0.6f, 1.0f);
  std::vector<float> level0(16);
  for (float& v : level0) v = g(rng) + 1e-3f;
  return Signature::quantize(make_pyramid(HistogramLayout::kLine, 16, level0));
}

class MergeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("inspire_merge_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A library with models `names` (signatures, samples and one extra kind), indexed at `when`.
  fs::path make(const std::string& file, const std::vector<std::string>& names, std::int64_t when,
                const std::string& analysis = "A1") {
    const fs::path p = dir_ / file;
    LibraryStore s = LibraryStore::open(p, OpenMode::kReadWrite);
    s.meta_set("analysis", analysis);
    s.meta_set("samples", "500");
    for (const std::string& n : names) {
      ModelRecord r;
      r.path = "/data/" + n + ".obj";
      r.hash = n + "@" + file;
      r.class_name = "data";
      r.faces = 12;
      r.indexed_at = when;
      BlobMap b = {{kBlobD3, random_signature(rng_).to_bytes()},
                   {kBlobD2, random_signature(rng_).to_bytes()},
                   {kBlobSamples, std::vector<std::uint8_t>(100, static_cast<std::uint8_t>(n.size()))},
                   {"extra", std::vector<std::uint8_t>{1, 2, 3}}};
      s.put_model(r, b, Stamp::kAsGiven);
    }
    return p;
  }

  fs::path dir_;
  std::mt19937 rng_{5};
};

}  // namespace

TEST_F(MergeTest, CopiesEveryModelBlobFailureAndSettingAndKeepsTheNewerCopy) {
  const fs::path a = make("a.inspire", {"m1", "m2", "both"}, 1000);
  const fs::path b = make("b.inspire", {"m3", "both"}, 2000);
  {
    LibraryStore s = LibraryStore::open(a, OpenMode::kReadWrite);
    s.record_failure({"/data/bad.ply", "h1", "no faces", 1500}, Stamp::kAsGiven);
    s.record_failure({"/data/m2.obj", "h2", "older failure", 500}, Stamp::kAsGiven);  // older than the model: dropped
  }
  const fs::path out = dir_ / "out.inspire";
  const MergeResult r = merge_libraries({a, b}, out);
  EXPECT_EQ(r.inputs, 2);
  EXPECT_EQ(r.models, 4);
  EXPECT_EQ(r.failures, 1);
  ASSERT_EQ(r.conflicts.size(), 1u);
  EXPECT_EQ(r.conflicts[0].path, "/data/both.obj");
  EXPECT_EQ(r.conflicts[0].kept_from, b.string());
  EXPECT_EQ(r.conflicts[0].dropped_from, a.string());
  EXPECT_EQ(r.conflicts[0].kept_indexed_at, 2000);
  EXPECT_FALSE(r.conflicts[0].same_content);
  EXPECT_EQ(r.graph.models, 4);

  const LibraryStore m = LibraryStore::open(out, OpenMode::kReadOnly);
  const LibraryStore sa = LibraryStore::open(a, OpenMode::kReadOnly);
  const LibraryStore sb = LibraryStore::open(b, OpenMode::kReadOnly);
  const auto models = m.models();
  ASSERT_EQ(models.size(), 4u);
  for (std::size_t i = 1; i < models.size(); ++i) EXPECT_LT(models[i - 1].path, models[i].path);  // ids in path order
  for (const ModelRecord& rec : models) {
    const bool from_b = rec.path == "/data/m3.obj" || rec.path == "/data/both.obj";
    const LibraryStore& src = from_b ? sb : sa;
    const auto orig = src.find_by_path(rec.path);
    ASSERT_TRUE(orig);
    EXPECT_EQ(rec.hash, orig->hash);
    EXPECT_EQ(rec.indexed_at, orig->indexed_at);
    EXPECT_EQ(rec.faces, orig->faces);
    EXPECT_EQ(m.get_blobs(rec.id), src.get_blobs(orig->id)) << rec.path;
    EXPECT_EQ(m.get_blobs(rec.id).size(), 4u);
  }
  const auto failures = m.failures();
  ASSERT_EQ(failures.size(), 1u);
  EXPECT_EQ(failures[0].path, "/data/bad.ply");
  EXPECT_EQ(failures[0].failed_at, 1500);
  EXPECT_EQ(m.meta_get("analysis"), "A1");
  EXPECT_EQ(m.meta_get("samples"), "500");
  EXPECT_TRUE(LibraryIndex::load(m).graph_stored());
  // No temporary file is left beside the output.
  for (const auto& e : fs::directory_iterator(dir_)) EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
}

TEST_F(MergeTest, RefusesMismatchedOrRepeatedInputsAndAnOutputInTheWay) {
  const fs::path a = make("a.inspire", {"m1"}, 1000);
  const fs::path b = make("b.inspire", {"m2"}, 1000, "A2");
  const fs::path out = dir_ / "out.inspire";
  auto refused = [&](const std::vector<fs::path>& in, const fs::path& o, const std::string& words, MergeOptions opt = {}) {
    try {
      merge_libraries(in, o, opt);
      ADD_FAILURE() << "merged";
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(words), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
  };
  refused({a, b}, out, "different analysis settings");
  EXPECT_FALSE(fs::exists(out));
  refused({a, dir_ / "." / "a.inspire"}, out, "given twice");
  refused({}, out, "no input");
  refused({a, dir_ / "missing.inspire"}, out, "does not exist");
  { std::ofstream(dir_ / "not.inspire") << "hello, not a library\n"; }
  refused({a, dir_ / "not.inspire"}, out, "not an Inspire library");
  refused({a}, dir_ / "nodir" / "out.inspire", "does not exist");
  // An existing output is replaced only when asked, or when it is an input.
  const fs::path c = make("c.inspire", {"m3"}, 1000);
  const std::string before = test::slurp_bytes(c);
  refused({a}, c, "--replace");
  EXPECT_EQ(test::slurp_bytes(c), before);
  MergeOptions replace;
  replace.replace = true;
  EXPECT_EQ(merge_libraries({a}, c, replace).models, 1);
  { std::ofstream(dir_ / "mesh.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"; }
  const std::string mesh = test::slurp_bytes(dir_ / "mesh.obj");
  refused({a}, dir_ / "mesh.obj", "not an Inspire library", replace);  // --replace replaces libraries only
  EXPECT_EQ(test::slurp_bytes(dir_ / "mesh.obj"), mesh);
  EXPECT_EQ(merge_libraries({a, c, make("d.inspire", {"m4"}, 1000)}, c).models, 2);  // c is an input: merged into it
  EXPECT_EQ(LibraryStore::open(c, OpenMode::kReadOnly).model_count(), 2);
}
