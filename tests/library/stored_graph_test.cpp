// The re-ranking graph made at index time and stored in the library: read back, it gives the
// same rankings as the graph built at load; updated incrementally after models are added,
// changed or removed, it equals a graph built from scratch bit for bit; a library without it,
// or whose models changed since, is told apart and served with a graph built at load.
#include "library/stored_graph.h"

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include "core/error.h"
#include "library/library_index.h"
#include "library/model_blobs.h"
#include "library/store.h"

using namespace inspire;
namespace fs = std::filesystem;

namespace {

// Points in the plane; similarity exp(-distance), rounded to 1/512 so that ties occur.
struct Point {
  float x = 0, y = 0;
};
float toy_similarity(const Point& a, const Point& b) {
  const float dx = a.x - b.x, dy = a.y - b.y;
  return std::round(std::exp(-std::sqrt(dx * dx + dy * dy)) * 512.0f) / 512.0f;
}
NeighbourhoodGraph::RowFn toy_rows(const std::vector<Point>& p) {
  return [&p](int i) {
    std::vector<float> r;
    for (const Point& q : p) r.push_back(toy_similarity(p[static_cast<std::size_t>(i)], q));
    return r;
  };
}
NeighbourhoodGraph::StridedRowFn toy_strided(const std::vector<Point>& p) {
  return [&p](int i, int first, int stride) {
    std::vector<float> r;
    for (std::size_t j = static_cast<std::size_t>(first); j < p.size(); j += static_cast<std::size_t>(stride))
      r.push_back(toy_similarity(p[static_cast<std::size_t>(i)], p[j]));
    return r;
  };
}
std::vector<Point> random_points(std::mt19937& rng, int n) {
  std::uniform_real_distribution<float> u(0.0f, 6.0f);
  std::vector<Point> p(static_cast<std::size_t>(n));
  for (Point& q : p) q = {u(rng), u(rng)};
  return p;
}

void expect_same_graph(const NeighbourhoodGraph& a, const NeighbourhoodGraph& b) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.kept(), b.kept());
  EXPECT_EQ(a.neighbours(), b.neighbours());
  EXPECT_EQ(a.similarities(), b.similarities());
  EXPECT_EQ(a.median_distance(), b.median_distance());
}

// A small signature (a 16-bin line pyramid) of random masses.
Signature random_signature(std::mt19937& rng) {
  std::gamma_distribution<float> g(0.6f, 1.0f);
  std::vector<float> level0(16);
  for (float& v : level0) v = g(rng) + 1e-3f;
  return Signature::quantize(make_pyramid(HistogramLayout::kLine, 16, level0));
}

class StoredGraphTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("inspire_stored_graph_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path lib() const { return dir_ / "lib.inspire"; }

  // Writes (or replaces) the model at path `name` with random signatures.
  void put(LibraryStore& s, const std::string& name) {
    ModelRecord r;
    r.path = (dir_ / "models" / (name + ".obj")).string();
    r.hash = name;
    r.class_name = "models";
    s.put_model(r, {{kBlobD3, random_signature(rng_).to_bytes()}, {kBlobD2, random_signature(rng_).to_bytes()}});
  }
  void fill(int n) {
    LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadWrite);
    for (int i = 0; i < n; ++i) put(s, "m" + std::to_string(i));
  }

  // The loaded index's ranking scores equal those of an index that built its graph, for a few
  // queries, with and without a model left out.
  void expect_rankings_as_built(const LibraryIndex& loaded) {
    const LibraryIndex built = LibraryIndex::from_signatures(
        loaded.models(), [&] { std::vector<Signature> v; for (int i = 0; i < loaded.size(); ++i) v.push_back(loaded.d3(i)); return v; }(),
        [&] { std::vector<Signature> v; for (int i = 0; i < loaded.size(); ++i) v.push_back(loaded.d2(i)); return v; }());
    for (int q = 0; q < 4; ++q) {
      const Signature query = q < 2 ? loaded.d3(q) : random_signature(rng_);
      for (int exclude : {-1, q}) {
        const auto a = loaded.ranking_scores(query, false, true, exclude);
        const auto b = built.ranking_scores(query, false, true, exclude);
        EXPECT_EQ(a, b) << "query " << q << " exclude " << exclude;
        EXPECT_NE(a, loaded.scan(query)) << "re-ranking changed nothing: the check would not see a wrong graph";
      }
    }
  }

  fs::path dir_;
  std::mt19937 rng_{31};
};

}  // namespace

TEST(NeighbourhoodGraphUpdate, EqualsBuildAfterAddsChangesAndRemovals) {
  std::mt19937 rng(7);
  // 2100 models: the median is sampled (stride 2), so the update takes its incremental path.
  for (int n0 : {2100, 40}) {
    std::vector<Point> before = random_points(rng, n0);
    const NeighbourhoodGraph g0 = NeighbourhoodGraph::build(n0, toy_rows(before));
    // Next version: every 300th removed, every 450th changed, 7 added at the end (new ids).
    std::vector<Point> after;
    std::vector<int> previous_of;
    for (int i = 0; i < n0; ++i) {
      if (i % 300 == 5) continue;
      after.push_back(before[static_cast<std::size_t>(i)]);
      previous_of.push_back(i);
      if (i % 450 == 11) {
        after.back() = random_points(rng, 1)[0];
        previous_of.back() = -1;
      }
    }
    for (const Point& p : random_points(rng, 7)) {
      after.push_back(p);
      previous_of.push_back(-1);
    }
    const int n1 = static_cast<int>(after.size());
    NeighbourhoodGraph::UpdateStats st;
    const NeighbourhoodGraph g1 =
        NeighbourhoodGraph::update(g0, previous_of, n1, toy_rows(after), toy_strided(after), {}, &st);
    const NeighbourhoodGraph built = NeighbourhoodGraph::build(n1, toy_rows(after));
    expect_same_graph(g1, built);
    if (n0 > 2000) {
      EXPECT_FALSE(st.rebuilt);
      EXPECT_LT(st.rows_scanned, n1 / 10);
      EXPECT_GT(st.strided_similarities, 0);
    }
    // The re-ranked scores of a query agree as well.
    std::vector<float> q;
    for (const Point& p : after) q.push_back(toy_similarity({3.0f, 3.0f}, p));
    EXPECT_EQ(g1.rerank(q), built.rerank(q));
    EXPECT_EQ(g1.rerank(q, 3), built.rerank(q, 3));
  }
}

TEST(NeighbourhoodGraphUpdate, RefusesPositionsOutOfOrder) {
  std::mt19937 rng(3);
  const std::vector<Point> p = random_points(rng, 10);
  const NeighbourhoodGraph g = NeighbourhoodGraph::build(10, toy_rows(p));
  std::vector<int> bad = {1, 0, 2, 3, 4, 5, 6, 7, 8, 9};
  EXPECT_THROW(NeighbourhoodGraph::update(g, bad, 10, toy_rows(p), toy_strided(p)), InputError);
  EXPECT_THROW(NeighbourhoodGraph::update(g, {0, 1}, 10, toy_rows(p), toy_strided(p)), InputError);
}

TEST_F(StoredGraphTest, StoredGraphGivesTheSameRankingsAsTheBuiltOne) {
  fill(40);
  {
    const LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadOnly);
    const LibraryIndex li = LibraryIndex::load(s);
    EXPECT_FALSE(li.graph_stored());  // not stored yet: built, and it says so
    EXPECT_NE(li.graph_note().find("inspire index"), std::string::npos);
  }
  {
    LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadWrite);
    const GraphUpdateResult r = update_stored_graph(s);
    EXPECT_EQ(r.action, GraphUpdateResult::Action::kBuilt);
    EXPECT_EQ(r.models, 40);
    EXPECT_EQ(update_stored_graph(s).action, GraphUpdateResult::Action::kCurrent);
  }
  const LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadOnly);
  const LibraryIndex li = LibraryIndex::load(s);
  ASSERT_TRUE(li.graph_stored());
  EXPECT_TRUE(li.graph_note().empty());
  expect_rankings_as_built(li);
  // A filter that leaves a model out gets a graph of its own.
  const LibraryIndex some = LibraryIndex::load(s, [](const ModelRecord& r) { return r.id != 3; });
  EXPECT_FALSE(some.graph_stored());
  EXPECT_EQ(some.size(), 39);
}

TEST_F(StoredGraphTest, AChangedLibraryIsToldApartAndItsGraphBroughtUpToDate) {
  fill(30);
  {
    LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadWrite);
    update_stored_graph(s);
    put(s, "m4");   // changed signature, same id
    put(s, "new");  // added
    ASSERT_TRUE(s.remove_model((dir_ / "models" / "m9.obj").string()));
  }
  {
    const LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadOnly);
    const LibraryIndex li = LibraryIndex::load(s);
    EXPECT_FALSE(li.graph_stored());
    EXPECT_NE(li.graph_note().find("other models"), std::string::npos) << li.graph_note();
    EXPECT_EQ(li.size(), 30);
  }
  {
    LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadWrite);
    const GraphUpdateResult r = update_stored_graph(s);
    EXPECT_NE(r.action, GraphUpdateResult::Action::kCurrent);
    EXPECT_EQ(r.models, 30);
  }
  const LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadOnly);
  const LibraryIndex li = LibraryIndex::load(s);
  ASSERT_TRUE(li.graph_stored());
  expect_rankings_as_built(li);
}

TEST_F(StoredGraphTest, IncrementalUpdateOfALargerLibraryEqualsABuild) {
  fill(2100);
  {
    LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadWrite);
    EXPECT_EQ(update_stored_graph(s).action, GraphUpdateResult::Action::kBuilt);
    for (int i = 0; i < 4; ++i) put(s, "added" + std::to_string(i));
    put(s, "m17");
    put(s, "m1500");
    ASSERT_TRUE(s.remove_model((dir_ / "models" / "m700.obj").string()));
    ASSERT_TRUE(s.remove_model((dir_ / "models" / "m2099.obj").string()));
    const GraphUpdateResult r = update_stored_graph(s);
    EXPECT_EQ(r.action, GraphUpdateResult::Action::kUpdated);
    EXPECT_LT(r.rows_scanned, 200);
  }
  const LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadOnly);
  const LibrarySignatures sigs = read_library_signatures(s);
  const StoredGraph stored = stored_graph_from_bytes(*s.get_library_blob(kLibraryBlobGraph));
  SignatureIndex index;
  for (const Signature& sig : sigs.d3) index.add(sig);
  index.commit();
  const NeighbourhoodGraph built = NeighbourhoodGraph::build(
      static_cast<int>(sigs.d3.size()), [&](int i) { return index.scan(sigs.d3[static_cast<std::size_t>(i)]); });
  expect_same_graph(stored.graph, built);
  EXPECT_TRUE(LibraryIndex::load(s).graph_stored());
}

TEST_F(StoredGraphTest, AnOlderLibraryIsReadAsItIsAndUpgradedByAWrite) {
  fill(12);
  {  // Downgrade the file by hand to schema version 2 (no library_blobs table).
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(lib().c_str(), &db), SQLITE_OK);
    EXPECT_EQ(sqlite3_exec(db, "DROP TABLE library_blobs; PRAGMA user_version = 2;", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(db);
  }
  {
    const LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadOnly);
    EXPECT_FALSE(s.get_library_blob(kLibraryBlobGraph).has_value());
    const LibraryIndex li = LibraryIndex::load(s);
    EXPECT_EQ(li.size(), 12);
    EXPECT_FALSE(li.graph_stored());
    EXPECT_NE(li.graph_note().find("none stored"), std::string::npos);
  }
  {
    LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadWrite);  // upgrades to version 3
    EXPECT_EQ(update_stored_graph(s).action, GraphUpdateResult::Action::kBuilt);
  }
  const LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadOnly);
  EXPECT_TRUE(LibraryIndex::load(s).graph_stored());
}

TEST_F(StoredGraphTest, ADamagedGraphIsPassedOverAndMadeAgain) {
  fill(10);
  LibraryStore s = LibraryStore::open(lib(), OpenMode::kReadWrite);
  update_stored_graph(s);
  std::vector<std::uint8_t> blob = *s.get_library_blob(kLibraryBlobGraph);
  EXPECT_NO_THROW(stored_graph_from_bytes(blob));
  for (std::size_t at : {std::size_t{2}, blob.size() / 2, blob.size() - 1}) {
    std::vector<std::uint8_t> bad = blob;
    bad[at] ^= 0x40;
    EXPECT_THROW(stored_graph_from_bytes(bad), InputError) << at;
  }
  for (std::size_t len : {std::size_t{0}, std::size_t{11}, blob.size() - 9}) {
    EXPECT_THROW(stored_graph_from_bytes(std::vector<std::uint8_t>(blob.begin(), blob.begin() + static_cast<std::ptrdiff_t>(len))),
                 InputError)
        << len;
  }
  blob[blob.size() / 2] ^= 0x40;
  s.put_library_blob(kLibraryBlobGraph, blob);
  {
    const LibraryIndex li = LibraryIndex::load(s);
    EXPECT_FALSE(li.graph_stored());
    EXPECT_NE(li.graph_note().find("damaged"), std::string::npos) << li.graph_note();
  }
  EXPECT_EQ(update_stored_graph(s).action, GraphUpdateResult::Action::kBuilt);
  EXPECT_TRUE(LibraryIndex::load(s).graph_stored());
}
