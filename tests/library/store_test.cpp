#include "library/store.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "core/error.h"

namespace fs = std::filesystem;
using namespace inspire;

namespace {

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::vector<std::uint8_t> filled(std::size_t n, std::uint8_t v) {
  return std::vector<std::uint8_t>(n, v);
}

ModelRecord record(const std::string& path, const std::string& hash, int faces = 12) {
  ModelRecord r;
  r.path = path;
  r.hash = hash;
  r.class_name = fs::path(path).parent_path().filename().string();
  r.faces = faces;
  r.vertices = faces / 2 + 2;
  r.transform.scale = 0.25f;
  r.transform.translation = Vec3(0.5f, -1.0f, 2.0f);
  r.file_size = 1234;
  r.mtime_ns = 1700000000123456789LL;
  return r;
}

// Runs raw SQL on a file with plain SQLite (to build foreign files or tamper with ours).
void raw_exec(const fs::path& p, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(p.c_str(), &db), SQLITE_OK);
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
  const std::string msg = err ? err : "";
  sqlite3_free(err);
  sqlite3_close(db);
  ASSERT_EQ(rc, SQLITE_OK) << msg;
}

std::string raw_query_text(const fs::path& p, const std::string& sql) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open_v2(p.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr), SQLITE_OK);
  std::string out;
  if (sqlite3_step(s) == SQLITE_ROW) {
    const auto* t = reinterpret_cast<const char*>(sqlite3_column_text(s, 0));
    out = t ? t : "";
  }
  sqlite3_finalize(s);
  sqlite3_close(db);
  return out;
}

// Expects `f` to throw InputError whose message contains every one of `parts`.
template <class F>
void expect_input_error(F&& f, std::initializer_list<std::string> parts) {
  try {
    f();
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
    for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' in: " << msg;
  }
}

class StoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("inspire_store_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    lib_ = dir_ / "lib.inspire";
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A library holding one model at `model_path` whose blobs are all filled with `tag`.
  void make_library_with(const std::string& model_path, std::uint8_t tag) {
    auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
    s.put_model(record(model_path, std::string(1, static_cast<char>(tag))),
                {{"d3", filled(5000, tag)}, {"samples", filled(70000, tag)}});
  }

  // Checks the model is entirely one version: its hash names the tag and every blob is
  // that tag, with exactly the kinds that version writes. Returns the tag.
  char expect_consistent(const LibraryStore& s, const std::string& model_path) {
    auto r = s.find_by_path(model_path);
    EXPECT_TRUE(r.has_value());
    if (!r) return 0;
    EXPECT_EQ(r->hash.size(), 1u);
    const char tag = r->hash[0];
    const auto kinds = s.blob_kinds(r->id);
    if (tag == 'A') {
      EXPECT_EQ(kinds, (std::vector<std::string>{"d3", "samples"}));
    } else {
      EXPECT_EQ(kinds, (std::vector<std::string>{"d3", "samples", "segments"}));
    }
    for (const auto& k : kinds) {
      const auto b = s.get_blob(r->id, k);
      EXPECT_TRUE(b.has_value());
      if (!b) continue;
      EXPECT_FALSE(b->empty());
      for (std::uint8_t v : *b)
        if (v != static_cast<std::uint8_t>(tag)) {
          ADD_FAILURE() << "blob " << k << " mixes versions";
          break;
        }
    }
    return tag;
  }

  fs::path dir_;
  fs::path lib_;
};

// The version-B write used by the crash tests (replaces the A version of the model).
std::int64_t put_version_b(LibraryStore& s, const std::string& model_path) {
  return s.put_model(record(model_path, "B", 24), {{"d3", filled(5000, 'B')},
                                                   {"samples", filled(70000, 'B')},
                                                   {"segments", filled(3000, 'B')}});
}

}  // namespace

TEST_F(StoreTest, CreatePutReopenReadBack) {
  std::int64_t id1 = 0, id2 = 0;
  {
    auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
    EXPECT_FALSE(s.read_only());
    EXPECT_EQ(s.model_count(), 0);
    const std::vector<float> d3 = {0.5f, -1.25f, 3.0e-7f, 42.0f};
    id1 = s.put_model(record("/data/Airplane/61.off", "h61", 100),
                      {{"d3", floats_to_blob(d3)}, {"d2", filled(10, 7)}});
    id2 = s.put_model(record("/data/Chair/101.off", "h101", 200), {{"d3", filled(16, 1)}});
    s.meta_set("samples", "3000");
    s.meta_set("samples", "4000");  // replaced
    s.meta_set("descriptor_options", "{\"bins\":32}");
    EXPECT_NE(id1, id2);
  }
  // The header marks the file as ours, readable without SQLite.
  const std::string bytes = read_all(lib_);
  ASSERT_GE(bytes.size(), 100u);
  EXPECT_EQ(bytes.substr(0, 16), std::string("SQLite format 3\0", 16));
  EXPECT_EQ(bytes.substr(68, 4), "INSP");
  EXPECT_EQ(static_cast<unsigned char>(bytes[63]), kLibrarySchemaVersion);

  auto s = LibraryStore::open(lib_, OpenMode::kReadOnly);
  EXPECT_TRUE(s.read_only());
  const auto all = s.models();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].id, id1);
  EXPECT_EQ(all[0].path, "/data/Airplane/61.off");
  EXPECT_EQ(all[0].hash, "h61");
  EXPECT_EQ(all[0].class_name, "Airplane");
  EXPECT_EQ(all[0].faces, 100);
  EXPECT_EQ(all[0].vertices, 52);
  EXPECT_FLOAT_EQ(all[0].transform.scale, 0.25f);
  EXPECT_FLOAT_EQ(all[0].transform.translation.x(), 0.5f);
  EXPECT_FLOAT_EQ(all[0].transform.translation.y(), -1.0f);
  EXPECT_FLOAT_EQ(all[0].transform.translation.z(), 2.0f);
  EXPECT_EQ(all[0].file_size, 1234);
  EXPECT_EQ(all[0].mtime_ns, 1700000000123456789LL);
  EXPECT_GT(all[0].indexed_at, 1600000000);  // set by the store: a plausible unix time
  EXPECT_EQ(all[1].class_name, "Chair");

  const auto d3 = blob_to_floats(*s.get_blob(id1, "d3"));
  EXPECT_EQ(d3, (std::vector<float>{0.5f, -1.25f, 3.0e-7f, 42.0f}));
  EXPECT_EQ(*s.get_blob(id1, "d2"), filled(10, 7));
  EXPECT_FALSE(s.get_blob(id2, "d2").has_value());
  EXPECT_FALSE(s.get_blob(999, "d3").has_value());
  EXPECT_EQ(s.blob_kinds(id1), (std::vector<std::string>{"d2", "d3"}));

  const auto bulk = s.load_blobs("d3");
  ASSERT_EQ(bulk.size(), 2u);
  EXPECT_EQ(bulk[0].model_id, id1);
  EXPECT_EQ(bulk[1].model_id, id2);
  EXPECT_EQ(bulk[1].data, filled(16, 1));
  EXPECT_EQ(s.models_without("d2"), std::vector<std::int64_t>{id2});
  EXPECT_TRUE(s.load_blobs("segments").empty());

  EXPECT_EQ(s.find_by_path("/data/Chair/101.off")->id, id2);
  EXPECT_EQ(s.find_by_id(id1)->path, "/data/Airplane/61.off");
  EXPECT_FALSE(s.find_by_path("/data/nope.off").has_value());
  EXPECT_EQ(s.meta_get("samples"), "4000");
  EXPECT_FALSE(s.meta_get("nope").has_value());
  EXPECT_EQ(s.meta_all().size(), 2u);

  // A read-only store refuses writes (programming error, not bad input).
  EXPECT_THROW(s.meta_set("x", "y"), std::logic_error);
  EXPECT_THROW(s.put_model(record("/x/a.off", "h"), {}), std::logic_error);
}

TEST_F(StoreTest, ReplacingAPathReplacesEveryTraceAtomically) {
  auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
  const auto id = s.put_model(record("/m/Cup/1.off", "old"),
                              {{"d3", filled(8, 1)}, {"segments", filled(8, 2)}});
  const auto other = s.put_model(record("/m/Cup/2.off", "x"), {{"segments", filled(4, 9)}});
  const auto id_again = s.put_model(record("/m/Cup/1.off", "new", 48), {{"d3", filled(8, 3)}});
  EXPECT_EQ(id_again, id);  // stable id
  EXPECT_EQ(s.model_count(), 2);
  const auto r = s.find_by_path("/m/Cup/1.off");
  EXPECT_EQ(r->hash, "new");
  EXPECT_EQ(r->faces, 48);
  EXPECT_EQ(*s.get_blob(id, "d3"), filled(8, 3));
  EXPECT_FALSE(s.get_blob(id, "segments").has_value());  // old version's kind is gone
  EXPECT_EQ(*s.get_blob(other, "segments"), filled(4, 9));  // other models untouched
}

TEST_F(StoreTest, BlobsOfNewKindsAddToAnExistingModel) {
  auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
  const auto id = s.put_model(record("/m/Ant/1.off", "h"), {{"d3", filled(100, 5)}});
  EXPECT_EQ(s.models_without("segments"), std::vector<std::int64_t>{id});
  EXPECT_TRUE(s.add_blobs(id, {{"segments", filled(3, 1)}, {"local_sig", {}}}));
  EXPECT_EQ(s.blob_kinds(id), (std::vector<std::string>{"d3", "local_sig", "segments"}));
  EXPECT_EQ(*s.get_blob(id, "d3"), filled(100, 5));  // kept
  const auto empty = s.get_blob(id, "local_sig");    // empty blob: present, zero bytes
  ASSERT_TRUE(empty.has_value());
  EXPECT_TRUE(empty->empty());
  EXPECT_TRUE(s.add_blobs(id, {{"segments", filled(2, 8)}}));  // replaces that kind only
  EXPECT_EQ(*s.get_blob(id, "segments"), filled(2, 8));
  EXPECT_TRUE(s.models_without("segments").empty());
  EXPECT_FALSE(s.add_blobs(id + 100, {{"segments", filled(2, 8)}}));
  EXPECT_EQ(s.remove_blob_kind("segments"), 1);
  EXPECT_EQ(s.blob_kinds(id), (std::vector<std::string>{"d3", "local_sig"}));
  EXPECT_THROW(s.add_blobs(id, {{"", filled(1, 1)}}), std::invalid_argument);
  EXPECT_THROW(s.put_model(record("", "h"), {}), std::invalid_argument);
}

TEST_F(StoreTest, RemoveModelTakesItsBlobs) {
  auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
  s.put_model(record("/m/A/1.off", "h1"), {{"d3", filled(4, 1)}});
  const auto id2 = s.put_model(record("/m/A/2.off", "h2"), {{"d3", filled(4, 2)}});
  EXPECT_TRUE(s.remove_model("/m/A/1.off"));
  EXPECT_FALSE(s.remove_model("/m/A/1.off"));
  const auto bulk = s.load_blobs("d3");
  ASSERT_EQ(bulk.size(), 1u);
  EXPECT_EQ(bulk[0].model_id, id2);
  EXPECT_EQ(raw_query_text(lib_, "SELECT count(*) FROM blobs"), "1");
}

TEST_F(StoreTest, RandomBytesFileIsRejectedAndUntouched) {
  std::mt19937 rng(7);
  std::string junk(8192, '\0');
  for (auto& c : junk) c = static_cast<char>(rng());
  std::ofstream(lib_, std::ios::binary) << junk;
  for (OpenMode m : {OpenMode::kReadWrite, OpenMode::kReadOnly})
    expect_input_error([&] { LibraryStore::open(lib_, m); },
                       {lib_.string(), "not an Inspire library", "not an SQLite database"});
  EXPECT_EQ(read_all(lib_), junk);
  for (const char* suffix : {"-wal", "-shm", "-journal"})
    EXPECT_FALSE(fs::exists(lib_.string() + suffix)) << suffix;

  // A short text file (less than a header) too.
  const fs::path txt = dir_ / "notes.txt";
  std::ofstream(txt) << "hello\n";
  expect_input_error([&] { LibraryStore::open(txt, OpenMode::kReadWrite); },
                     {txt.string(), "not an Inspire library"});
  EXPECT_EQ(read_all(txt), "hello\n");
}

TEST_F(StoreTest, ForeignSqliteDatabaseIsRejectedAndUntouched) {
  const fs::path other = dir_ / "photos.db";
  raw_exec(other, "CREATE TABLE photos(id INTEGER PRIMARY KEY, name TEXT);"
                  "INSERT INTO photos(name) VALUES('cat');");
  const fs::path wal = dir_ / "app.db";  // another app's WAL database with its own id
  raw_exec(wal, "PRAGMA journal_mode=WAL; PRAGMA application_id=1234;"
                "CREATE TABLE t(x); INSERT INTO t VALUES(1);");
  for (const fs::path& p : {other, wal}) {
    const std::string before = read_all(p);
    for (OpenMode m : {OpenMode::kReadWrite, OpenMode::kReadOnly})
      expect_input_error([&] { LibraryStore::open(p, m); },
                         {p.string(), "not an Inspire library", "application_id"});
    EXPECT_EQ(read_all(p), before) << p;
    EXPECT_FALSE(fs::exists(p.string() + "-wal"));
    EXPECT_FALSE(fs::exists(p.string() + "-shm"));
  }
  EXPECT_EQ(raw_query_text(other, "SELECT name FROM photos"), "cat");
}

TEST_F(StoreTest, NewerSchemaIsRejectedAndUntouched) {
  make_library_with("/m/A/1.off", 'A');
  raw_exec(lib_, "PRAGMA user_version = 7");
  const std::string before = read_all(lib_);
  for (OpenMode m : {OpenMode::kReadWrite, OpenMode::kReadOnly})
    expect_input_error([&] { LibraryStore::open(lib_, m); },
                       {lib_.string(), "schema version 7", "newer"});
  EXPECT_EQ(read_all(lib_), before);
}

// An older schema is upgraded only through a write open, and an upgrade that fails rolls
// back whole. (Version 0 with tables present is a damaged file: the 0 -> 1 step fails.)
TEST_F(StoreTest, FailedUpgradeLeavesTheLibraryAsItWas) {
  make_library_with("/m/A/1.off", 'A');
  raw_exec(lib_, "PRAGMA user_version = 0");
  expect_input_error([&] { LibraryStore::open(lib_, OpenMode::kReadOnly); },
                     {lib_.string(), "older", "upgrade"});
  expect_input_error([&] { LibraryStore::open(lib_, OpenMode::kReadWrite); },
                     {lib_.string(), "upgrading the schema"});
  EXPECT_EQ(raw_query_text(lib_, "PRAGMA user_version"), "0");
  EXPECT_EQ(raw_query_text(lib_, "SELECT hash FROM models"), "A");
  EXPECT_EQ(raw_query_text(lib_, "PRAGMA integrity_check"), "ok");
}

TEST_F(StoreTest, UnwritableOrMissingPathsGiveOneClearError) {
  // Tests run as root, so permissions would not stop us: use paths no one can create.
  const fs::path file = dir_ / "a_file";
  std::ofstream(file) << "x";
  const fs::path under_file = file / "lib.inspire";
  expect_input_error([&] { LibraryStore::open(under_file, OpenMode::kReadWrite); },
                     {under_file.string(), "not a directory"});
  const fs::path no_dir = dir_ / "missing_dir" / "lib.inspire";
  expect_input_error([&] { LibraryStore::open(no_dir, OpenMode::kReadWrite); },
                     {no_dir.string(), "does not exist"});
  EXPECT_FALSE(fs::exists(dir_ / "missing_dir"));
  // /proc refuses new files even for root: SQLite's own failure is reported.
  const fs::path in_proc = "/proc/inspire_store_test.inspire";
  expect_input_error([&] { LibraryStore::open(in_proc, OpenMode::kReadWrite); },
                     {in_proc.string(), "cannot create"});
  EXPECT_FALSE(fs::exists(in_proc));
  // A directory given as the library.
  expect_input_error([&] { LibraryStore::open(dir_, OpenMode::kReadWrite); },
                     {dir_.string(), "is a directory"});
  // Read-only open of a missing file must not create it.
  expect_input_error([&] { LibraryStore::open(lib_, OpenMode::kReadOnly); },
                     {lib_.string(), "does not exist"});
  EXPECT_FALSE(fs::exists(lib_));
}

TEST_F(StoreTest, EmptyFileBecomesALibraryOnlyWhenWriting) {
  std::ofstream(lib_).close();
  expect_input_error([&] { LibraryStore::open(lib_, OpenMode::kReadOnly); },
                     {lib_.string(), "empty"});
  EXPECT_EQ(fs::file_size(lib_), 0u);
  {
    auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
    s.put_model(record("/m/A/1.off", "h"), {});
  }
  EXPECT_EQ(LibraryStore::open(lib_, OpenMode::kReadOnly).model_count(), 1);
}

TEST_F(StoreTest, FailedWriteRollsBackAndStoreStaysUsable) {
  make_library_with("/m/A/1.off", 'A');
  auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
  for (const char* fail_at : {"deleted", "row", "blob"}) {
    s.set_fault_hook_for_testing([fail_at](const char* step) {
      if (std::string(step) == fail_at) throw std::runtime_error("injected");
    });
    EXPECT_THROW(put_version_b(s, "/m/A/1.off"), std::runtime_error) << fail_at;
    EXPECT_EQ(expect_consistent(s, "/m/A/1.off"), 'A') << fail_at;
  }
  s.set_fault_hook_for_testing(nullptr);
  put_version_b(s, "/m/A/1.off");
  EXPECT_EQ(expect_consistent(s, "/m/A/1.off"), 'B');
}

// A process that dies inside put_model (at each step of it) leaves the old model whole;
// the next run can write the new one.
TEST_F(StoreTest, ProcessDyingMidWriteLeavesTheOldModel) {
  for (const char* die_at : {"deleted", "row", "blob"}) {
    fs::remove(lib_);
    make_library_with("/m/A/1.off", 'A');
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      int code = 3;  // reaching the end means the hook never fired
      try {
        auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
        s.set_fault_hook_for_testing([die_at](const char* step) {
          if (std::string(step) == die_at) ::_exit(0);  // no destructors, no rollback
        });
        put_version_b(s, "/m/A/1.off");
      } catch (...) {
        code = 4;
      }
      ::_exit(code);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status));
    ASSERT_EQ(WEXITSTATUS(status), 0) << "child did not die at " << die_at;
    {
      auto s = LibraryStore::open(lib_, OpenMode::kReadOnly);
      EXPECT_EQ(expect_consistent(s, "/m/A/1.off"), 'A') << die_at;
      EXPECT_EQ(s.model_count(), 1);
    }
    EXPECT_EQ(raw_query_text(lib_, "PRAGMA integrity_check"), "ok");
    auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
    put_version_b(s, "/m/A/1.off");
    EXPECT_EQ(expect_consistent(s, "/m/A/1.off"), 'B');
  }
}

// SIGKILL at an arbitrary moment of a stream of replacements: whatever moment it lands,
// the model is one version or the other and the file is intact.
TEST_F(StoreTest, SigkillDuringWritesLeavesAConsistentLibrary) {
  make_library_with("/m/A/1.off", 'A');
  for (int round = 0; round < 3; ++round) {
    int pipefd[2];
    ASSERT_EQ(::pipe(pipefd), 0);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::close(pipefd[0]);
      try {
        auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
        for (int i = 0;; ++i) {
          if (i % 2 == 0) {
            put_version_b(s, "/m/A/1.off");
          } else {
            s.put_model(record("/m/A/1.off", "A"),
                        {{"d3", filled(5000, 'A')}, {"samples", filled(70000, 'A')}});
          }
          // Also a stream of new models, so kills land in inserts as well as updates.
          s.put_model(record("/m/B/" + std::to_string(i % 50) + ".off", "n"),
                      {{"d3", filled(20000, 'n')}});
          const char c = 'x';
          if (::write(pipefd[1], &c, 1) != 1) ::_exit(5);
        }
      } catch (...) {
        ::_exit(4);
      }
    }
    ::close(pipefd[1]);
    char buf[8];
    std::size_t got = 0;
    while (got < 5) {  // let the child commit a few writes before the kill
      const ssize_t n = ::read(pipefd[0], buf, 1);
      if (n <= 0) break;
      got += static_cast<std::size_t>(n);
    }
    EXPECT_EQ(got, 5u) << "child stopped early";
    ::usleep(static_cast<useconds_t>(1000 * (2 + 3 * round)));
    ::kill(pid, SIGKILL);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ::close(pipefd[0]);
    EXPECT_TRUE(WIFSIGNALED(status)) << "child exited with " << WEXITSTATUS(status);

    auto s = LibraryStore::open(lib_, OpenMode::kReadOnly);
    const char tag = expect_consistent(s, "/m/A/1.off");
    EXPECT_TRUE(tag == 'A' || tag == 'B');
    for (const auto& r : s.models()) {
      if (r.hash != "n") continue;
      const auto b = s.get_blob(r.id, "d3");
      ASSERT_TRUE(b.has_value()) << r.path;
      EXPECT_EQ(*b, filled(20000, 'n')) << r.path;
    }
    EXPECT_EQ(raw_query_text(lib_, "PRAGMA integrity_check"), "ok");
  }
}

TEST_F(StoreTest, WritesFromManyThreadsAllLand) {
  auto s = LibraryStore::open(lib_, OpenMode::kReadWrite);
  constexpr int kThreads = 4, kPer = 25;
  std::vector<std::thread> ts;
  for (int t = 0; t < kThreads; ++t)
    ts.emplace_back([&s, t] {
      for (int i = 0; i < kPer; ++i) {
        const std::string p = "/m/T" + std::to_string(t) + "/" + std::to_string(i) + ".off";
        const auto id = s.put_model(record(p, p), {{"d3", filled(64, static_cast<std::uint8_t>(t))}});
        EXPECT_EQ(s.find_by_id(id)->path, p);
      }
    });
  for (auto& t : ts) t.join();
  EXPECT_EQ(s.model_count(), kThreads * kPer);
  std::size_t n = 0;
  s.for_each_blob("d3", [&](std::int64_t id, const std::uint8_t* p, std::size_t size) {
    EXPECT_EQ(size, 64u);
    EXPECT_GT(id, 0);
    EXPECT_NE(p, nullptr);
    ++n;
  });
  EXPECT_EQ(n, static_cast<std::size_t>(kThreads * kPer));
}

TEST_F(StoreTest, ReaderSeesCommittedWritesOfAnotherConnection) {
  auto w = LibraryStore::open(lib_, OpenMode::kReadWrite);
  w.put_model(record("/m/A/1.off", "h1"), {});
  auto r = LibraryStore::open(lib_, OpenMode::kReadOnly);
  EXPECT_EQ(r.model_count(), 1);
  w.put_model(record("/m/A/2.off", "h2"), {});
  EXPECT_EQ(r.model_count(), 2);
  EXPECT_EQ(r.find_by_path("/m/A/2.off")->hash, "h2");
}

TEST(BlobFloats, RoundTripAndDamagedSize) {
  const std::vector<float> v = {1.0f, -0.0f, 1e-30f, 3.5e30f, 0.1f};
  const auto b = floats_to_blob(v);
  ASSERT_EQ(b.size(), 20u);
  EXPECT_EQ(b[0], 0x00);  // little-endian 1.0f = 00 00 80 3f
  EXPECT_EQ(b[3], 0x3f);
  EXPECT_EQ(blob_to_floats(b), v);
  EXPECT_TRUE(blob_to_floats(std::vector<std::uint8_t>{}).empty());
  EXPECT_THROW(blob_to_floats(std::vector<std::uint8_t>(7)), InputError);
}
