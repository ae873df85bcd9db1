// The indexer against bad files and damaged libraries: a file it cannot use is recorded with
// its hash and passed over until it changes; a model whose stored blobs fail their check is
// made again without --force; the rest of the folder is indexed either way.
#include "library/indexer.h"

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <fstream>
#include <string>

#include "io/export_mesh.h"
#include "library/library_index.h"
#include "library/model_blobs.h"
#include "library/store.h"
#include "test_util.h"

using namespace inspire;
namespace fs = std::filesystem;

namespace {

class IndexerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("inspire_indexer_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "data" / "Box");
    const Mesh box = test::make_box(Vec3(0, 0, 0), Vec3(1, 2, 3));
    const Mesh sphere = test::make_sphere(Vec3(0, 0, 0), 1.0f, 2);
    const Mesh both = test::merge(box, test::make_sphere(Vec3(0, 3, 0), 0.5f, 2));
    export_meshes({{"box", &box}}, dir_ / "data" / "Box" / "a.obj");
    export_meshes({{"sphere", &sphere}}, dir_ / "data" / "Box" / "b.obj");
    export_meshes({{"both", &both}}, dir_ / "data" / "Box" / "c.obj");
    write("bad.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                     "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0.5 1 2 3\n");
    options_.threads = 2;
    options_.analyze.sampling.count = 400;
  }
  void TearDown() override { fs::remove_all(dir_); }

  void write(const std::string& name, const std::string& contents) {
    std::ofstream(dir_ / "data" / "Box" / name, std::ios::binary) << contents;
  }
  IndexResult index() { return index_library({dir_ / "data"}, library(), options_); }
  fs::path library() const { return dir_ / "lib.inspire"; }
  std::string bad() const { return (dir_ / "data" / "Box" / "bad.ply").string(); }

  fs::path dir_;
  IndexOptions options_;
};

}  // namespace

TEST_F(IndexerTest, AFailedFileIsRecordedAndPassedOverUntilItChanges) {
  IndexResult r = index();
  EXPECT_EQ(r.added, 3);
  EXPECT_EQ(r.failed, 1);
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_EQ(r.errors[0].path, bad());
  EXPECT_FALSE(r.errors[0].earlier);
  EXPECT_FALSE(r.errors[0].message.empty());
  {
    const LibraryStore store = LibraryStore::open(library(), OpenMode::kReadOnly);
    const auto failures = store.failures();
    ASSERT_EQ(failures.size(), 1u);
    EXPECT_EQ(failures[0].path, bad());
    EXPECT_EQ(failures[0].message, r.errors[0].message);
    EXPECT_FALSE(failures[0].hash.empty());
    EXPECT_GT(failures[0].failed_at, 0);
  }

  // Unchanged: passed over, still listed (as refused before), nothing tried.
  r = index();
  EXPECT_EQ(r.unchanged, 3);
  EXPECT_EQ(r.failed, 0);
  EXPECT_EQ(r.refused_before, 1);
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_TRUE(r.errors[0].earlier);
  EXPECT_EQ(r.errors[0].path, bad());

  // --retry-failed tries it again (and it fails again).
  options_.retry_failed = true;
  r = index();
  EXPECT_EQ(r.failed, 1);
  EXPECT_EQ(r.refused_before, 0);
  options_.retry_failed = false;

  // Mended: indexed, and its failure forgotten.
  write("bad.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                   "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n"
                   "3 0 1 2\n3 0 1 3\n");
  r = index();
  EXPECT_EQ(r.added, 1);
  EXPECT_EQ(r.failed + r.refused_before, 0);
  EXPECT_TRUE(LibraryStore::open(library(), OpenMode::kReadOnly).failures().empty());
}

TEST_F(IndexerTest, ADamagedBlobIsMadeAgainWithoutForce) {
  ASSERT_EQ(index().added, 3);
  std::string victim;
  {
    LibraryStore rw = LibraryStore::open(library(), OpenMode::kReadWrite);
    const ModelRecord rec = rw.models().front();
    victim = rec.path;
    ASSERT_TRUE(rw.add_blobs(rec.id, {{kBlobD3, std::vector<std::uint8_t>{1, 2, 3}}}));
  }
  {
    const LibraryStore store = LibraryStore::open(library(), OpenMode::kReadOnly);
    const LibraryIndex li = LibraryIndex::load(store);  // served without it, and says so
    EXPECT_EQ(li.size(), 2);
    ASSERT_EQ(li.damaged().size(), 1u);
    EXPECT_EQ(li.damaged()[0].path, victim);
    EXPECT_NE(li.damaged()[0].message.find(victim), std::string::npos);
    EXPECT_NE(li.damaged()[0].message.find("d3"), std::string::npos);
  }
  const IndexResult r = index();
  EXPECT_EQ(r.repaired, 1);
  EXPECT_EQ(r.unchanged, 2);
  EXPECT_EQ(r.failed, 0);
  EXPECT_EQ(r.refused_before, 1);  // bad.ply, recorded by the first run
  const LibraryStore store = LibraryStore::open(library(), OpenMode::kReadOnly);
  const LibraryIndex li = LibraryIndex::load(store);
  EXPECT_EQ(li.size(), 3);
  EXPECT_TRUE(li.damaged().empty());
}

// A version 1 library (before the failures table) is read as it is and upgraded by the indexer.
TEST_F(IndexerTest, AVersionOneLibraryIsReadAndUpgraded) {
  ASSERT_EQ(index().added, 3);
  {  // Downgrade the file by hand: drop the table and the version.
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(library().c_str(), &db), SQLITE_OK);
    EXPECT_EQ(sqlite3_exec(db, "DROP TABLE failures; DROP TABLE library_blobs; PRAGMA user_version = 1;", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(db);
  }
  {
    const LibraryStore store = LibraryStore::open(library(), OpenMode::kReadOnly);
    EXPECT_EQ(LibraryIndex::load(store).size(), 3);
    EXPECT_TRUE(store.failures().empty());
  }
  const IndexResult r = index();
  EXPECT_EQ(r.unchanged, 3);
  EXPECT_EQ(LibraryStore::open(library(), OpenMode::kReadOnly).failures().size(), 1u);
}

// A library segmented before shell parts (segmentation "v1") is segmented again by the next run
// from its stored samples, its signatures kept; the run after that finds nothing to do.
TEST_F(IndexerTest, ALibraryOfAnotherSegmentationIsSegmentedAgain) {
  options_.analyze.segmentation.shells.enabled = false;
  ASSERT_EQ(index().added, 3);
  LibraryStore before = LibraryStore::open(library(), OpenMode::kReadOnly);
  EXPECT_EQ(before.meta_get("segmentation").value_or(""), "v1");
  const auto c = before.find_by_path((dir_ / "data" / "Box" / "c.obj").string());
  ASSERT_TRUE(c);
  const auto d3 = before.get_blob(c->id, kBlobD3);
  options_.analyze.segmentation.shells.enabled = true;
  const IndexResult r = index();
  EXPECT_EQ(r.upgraded, 3);
  EXPECT_EQ(r.added + r.updated, 0);
  LibraryStore after = LibraryStore::open(library(), OpenMode::kReadOnly);
  EXPECT_EQ(after.meta_get("segmentation").value_or(""), segmentation_fingerprint(options_.analyze.segmentation));
  EXPECT_EQ(after.get_blob(c->id, kBlobD3), d3);
  // The box and the sphere of c.obj are two shells: no segment holds faces of both, and the
  // sphere (the smaller shell) is one segment.
  const SegmentLabels seg = segment_labels_from_bytes(*after.get_blob(c->id, kBlobSegments));
  ASSERT_EQ(seg.face_segment.size(), 12u + 320u);
  for (std::size_t f = 13; f < seg.face_segment.size(); ++f) EXPECT_EQ(seg.face_segment[f], seg.face_segment[12]);
  for (std::size_t f = 0; f < 12; ++f) EXPECT_NE(seg.face_segment[f], seg.face_segment[12]);
  EXPECT_EQ(index().unchanged, 3);
}

// A library of models without panoramas (made before them, or with other panorama options)
// gets them from the files and the stored samples; nothing else is made again.
TEST_F(IndexerTest, AnOlderLibraryGetsItsPanoramasWithoutReanalysis) {
  ASSERT_EQ(index().added, 3);
  std::vector<std::vector<std::uint8_t>> made, d3_before;
  {
    LibraryStore s = LibraryStore::open(library(), OpenMode::kReadWrite);
    for (const ModelRecord& m : s.models()) {
      made.push_back(*s.get_blob(m.id, kBlobPanorama));
      d3_before.push_back(*s.get_blob(m.id, kBlobD3));
    }
    EXPECT_EQ(s.remove_blob_kind(kBlobPanorama), 3);
    EXPECT_FALSE(LibraryIndex::load(s).global_index().fuses());
  }
  IndexResult r = index();
  EXPECT_EQ(r.panoramas_added, 3);
  EXPECT_EQ(r.added + r.updated + r.repaired, 0);
  LibraryStore s = LibraryStore::open(library(), OpenMode::kReadOnly);
  const std::vector<ModelRecord> models = s.models();
  ASSERT_EQ(models.size(), 3u);
  for (std::size_t i = 0; i < models.size(); ++i) {
    EXPECT_EQ(*s.get_blob(models[i].id, kBlobPanorama), made[i]) << "the same panorama as a fresh analysis";
    EXPECT_EQ(*s.get_blob(models[i].id, kBlobD3), d3_before[i]);
  }
  const LibraryIndex index = LibraryIndex::load(s);
  EXPECT_TRUE(index.global_index().fuses());
  EXPECT_TRUE(index.graph_stored()) << index.graph_note();
  EXPECT_EQ(index_library({dir_ / "data"}, library(), options_).panoramas_added, 0);
}
