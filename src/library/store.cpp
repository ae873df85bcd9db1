#include "library/store.h"

#include <sqlite3.h>

#include <array>
#include <bit>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <mutex>
#include <stdexcept>
#include <system_error>
#include <unordered_map>

#include "core/error.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

// Schema migrations, applied in order inside one transaction: entry k takes a library
// from version k to k + 1 (entry 0 creates the tables in an empty file). To change the
// schema, append an entry and bump kLibrarySchemaVersion; never edit a shipped entry.
constexpr const char* kMigrations[] = {
    // 0 -> 1
    R"sql(
CREATE TABLE meta(
  key   TEXT PRIMARY KEY NOT NULL,
  value TEXT NOT NULL
);
CREATE TABLE models(
  id         INTEGER PRIMARY KEY,
  path       TEXT NOT NULL UNIQUE,
  hash       TEXT NOT NULL,
  class      TEXT NOT NULL,
  faces      INTEGER NOT NULL,
  vertices   INTEGER NOT NULL,
  scale      REAL NOT NULL,
  tx         REAL NOT NULL,
  ty         REAL NOT NULL,
  tz         REAL NOT NULL,
  file_size  INTEGER NOT NULL DEFAULT 0,
  mtime_ns   INTEGER NOT NULL DEFAULT 0,
  indexed_at INTEGER NOT NULL
);
CREATE INDEX models_class ON models(class);
CREATE TABLE blobs(
  id       INTEGER PRIMARY KEY,
  model_id INTEGER NOT NULL REFERENCES models(id) ON DELETE CASCADE,
  kind     TEXT NOT NULL,
  data     BLOB NOT NULL,
  UNIQUE(model_id, kind)
);
CREATE INDEX blobs_kind ON blobs(kind, model_id);
)sql",
    // 1 -> 2
    R"sql(
CREATE TABLE failures(
  path      TEXT PRIMARY KEY NOT NULL,
  hash      TEXT NOT NULL,
  message   TEXT NOT NULL,
  failed_at INTEGER NOT NULL
);
)sql",
    // 2 -> 3
    R"sql(
CREATE TABLE library_blobs(
  kind    TEXT PRIMARY KEY NOT NULL,
  data    BLOB NOT NULL,
  made_at INTEGER NOT NULL
);
)sql",
};
static_assert(std::size(kMigrations) == kLibrarySchemaVersion,
              "one migration per schema version");

// Page size of new libraries. Blobs are 10 KB .. 10 MB, so large pages mean fewer
// overflow pages to chase. Measured on 304 models with a 150 KB and a 96 KB blob each:
// for_each_blob of one kind takes 16-20 ms at 64 KiB, 28-34 ms at 16 KiB, 45-57 ms at
// SQLite's default 4 KiB; put_model takes 3.5, 2.7 and 3.5 ms a model (negligible next to
// analysing the model), so the bulk read for search decides.
constexpr int kPageSize = 65536;
constexpr int kBusyTimeoutMs = 5000;

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

// What the first 100 bytes of a file say, read without SQLite so nothing is touched.
struct FileHeader {
  std::uintmax_t size = 0;
  bool sqlite = false;
  std::uint32_t user_version = 0;
  std::uint32_t application_id = 0;
};

std::uint32_t be32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         std::uint32_t{p[3]};
}

FileHeader read_header(const fs::path& path) {
  FileHeader h;
  std::error_code ec;
  h.size = fs::file_size(path, ec);
  if (ec) throw InputError("cannot read library " + quoted(path) + ": " + ec.message());
  if (h.size == 0) return h;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot read library " + quoted(path) + ": " + std::strerror(errno));
  std::array<unsigned char, 100> b{};
  in.read(reinterpret_cast<char*>(b.data()), b.size());
  if (in.gcount() < static_cast<std::streamsize>(b.size())) return h;  // too short
  static const char kMagic[16] = "SQLite format 3";  // with its terminating NUL
  h.sqlite = std::memcmp(b.data(), kMagic, 16) == 0;
  h.user_version = be32(b.data() + 60);
  h.application_id = be32(b.data() + 68);
  return h;
}

bool nonempty_file(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec) && fs::file_size(p, ec) > 0 && !ec;
}

[[noreturn]] void not_ours(const fs::path& path, const std::string& why) {
  throw InputError(quoted(path) + " is not an Inspire library (" + why + ")");
}

[[noreturn]] void too_new(const fs::path& path, long long version) {
  throw InputError("library " + quoted(path) + " has schema version " + std::to_string(version) +
                   ", newer than this build of Inspire reads (" +
                   std::to_string(kLibrarySchemaVersion) + "); use a newer Inspire");
}

std::string hex32(std::uint32_t v) {
  char buf[11];
  std::snprintf(buf, sizeof buf, "0x%08X", v);
  return buf;
}

std::int64_t now_unix() {
  return std::chrono::duration_cast<std::chrono::seconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

namespace {

// Judges `path` before SQLite touches it: a directory, a device, a missing file opened for
// reading, a missing folder, or a header that is not ours or too new are InputErrors naming the
// problem. Returns whether the file exists. A hot rollback journal means an interrupted write
// whose header may be half-done: SQLite's recovery must run first, and the check after opening
// decides.
bool check_before_open(const fs::path& path, bool rw) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  const bool existed = fs::exists(st);
  if (existed && fs::is_directory(st))
    throw InputError(quoted(path) + " is a directory, not a library file");
  if (existed && !fs::is_regular_file(st))
    throw InputError(quoted(path) + " is not a regular file, so not a library file");
  if (!existed) {
    if (!rw) throw InputError("library " + quoted(path) + " does not exist");
    fs::path dir = path.parent_path();
    if (dir.empty()) dir = ".";
    const fs::file_status ds = fs::status(dir, ec);
    if (!fs::exists(ds))
      throw InputError("cannot create library " + quoted(path) + ": directory " + quoted(dir) +
                       " does not exist");
    if (!fs::is_directory(ds))
      throw InputError("cannot create library " + quoted(path) + ": " + quoted(dir) +
                       " is not a directory");
    return false;
  }
  const FileHeader h = read_header(path);
  const bool hot_journal = nonempty_file(path.string() + "-journal");
  if (h.size == 0 && !hot_journal) {
    if (!rw) not_ours(path, "the file is empty");
  } else if (!h.sqlite && !hot_journal) {
    not_ours(path, "not an SQLite database");
  } else if (!hot_journal) {
    if (h.application_id != static_cast<std::uint32_t>(kLibraryApplicationId))
      not_ours(path, "an SQLite database with application_id " + hex32(h.application_id));
    if (h.user_version > static_cast<std::uint32_t>(kLibrarySchemaVersion))
      too_new(path, h.user_version);
  }
  return true;
}

}  // namespace

struct LibraryStore::Impl {
  fs::path path;
  bool read_only = true;
  sqlite3* db = nullptr;
  mutable std::mutex mu;
  mutable std::unordered_map<const char*, sqlite3_stmt*> stmts;  // keyed by SQL literal
  std::function<void(const char*)> fault_hook;

  ~Impl() {
    for (auto& [sql, s] : stmts) sqlite3_finalize(s);
    if (db) sqlite3_close_v2(db);
  }

  // One line naming the file, the operation and SQLite's (and the OS's) reason.
  [[noreturn]] void fail(const std::string& doing, int rc) const {
    std::string why = db ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
    const int primary = rc & 0xff;
    if (primary == SQLITE_NOTADB) not_ours(path, "not an SQLite database");
    if (primary == SQLITE_BUSY) why += " (another process holds it)";
    if (db && (primary == SQLITE_CANTOPEN || primary == SQLITE_IOERR ||
               primary == SQLITE_READONLY || primary == SQLITE_FULL)) {
      const int e = sqlite3_system_errno(db);
      if (e != 0) why += std::string(" (") + std::strerror(e) + ")";
    }
    throw InputError("library " + quoted(path) + ": " + doing + ": " + why);
  }

  void exec(const char* sql, const char* doing) const {
    const int rc = sqlite3_exec(db, sql, nullptr, nullptr, nullptr);
    if (rc != SQLITE_OK) fail(doing, rc);
  }

  void hook(const char* step) const {
    if (fault_hook) fault_hook(step);
  }

  void require_writable() const {
    if (read_only)
      throw std::logic_error("library " + quoted(path) + " is open read-only; cannot write");
  }

  // A cached prepared statement, reset and unbound when the guard goes away.
  class Stmt {
   public:
    Stmt(const Impl& im, const char* sql, const char* doing) : im_(im), doing_(doing) {
      auto it = im.stmts.find(sql);
      if (it == im.stmts.end()) {
        sqlite3_stmt* s = nullptr;
        const int rc = sqlite3_prepare_v3(im.db, sql, -1, SQLITE_PREPARE_PERSISTENT, &s, nullptr);
        if (rc != SQLITE_OK) im.fail(doing, rc);
        it = im.stmts.emplace(sql, s).first;
      }
      s_ = it->second;
    }
    ~Stmt() {
      sqlite3_reset(s_);
      sqlite3_clear_bindings(s_);
    }
    Stmt(const Stmt&) = delete;
    Stmt& operator=(const Stmt&) = delete;

    Stmt& bind(int i, std::int64_t v) { return check(sqlite3_bind_int64(s_, i, v)); }
    Stmt& bind(int i, double v) { return check(sqlite3_bind_double(s_, i, v)); }
    Stmt& bind(int i, const std::string& v) {
      return check(sqlite3_bind_text64(s_, i, v.data(), v.size(), SQLITE_STATIC, SQLITE_UTF8));
    }
    Stmt& bind(int i, const std::vector<std::uint8_t>& v) {
      // An empty vector's data() may be null, which SQLite would store as NULL.
      if (v.empty()) return check(sqlite3_bind_zeroblob(s_, i, 0));
      return check(sqlite3_bind_blob64(s_, i, v.data(), v.size(), SQLITE_STATIC));
    }
    // True while a row is available.
    bool step() {
      const int rc = sqlite3_step(s_);
      if (rc == SQLITE_ROW) return true;
      if (rc == SQLITE_DONE) return false;
      im_.fail(doing_, rc);
    }
    void run() {
      while (step()) {
      }
    }
    std::int64_t i64(int c) const { return sqlite3_column_int64(s_, c); }
    double real(int c) const { return sqlite3_column_double(s_, c); }
    std::string text(int c) const {
      const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(s_, c));
      return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(s_, c))) : "";
    }
    const std::uint8_t* blob(int c, std::size_t* size) const {
      const void* p = sqlite3_column_blob(s_, c);
      *size = static_cast<std::size_t>(sqlite3_column_bytes(s_, c));
      return static_cast<const std::uint8_t*>(p);
    }
    std::vector<std::uint8_t> blob(int c) const {
      std::size_t n = 0;
      const std::uint8_t* p = blob(c, &n);
      return n ? std::vector<std::uint8_t>(p, p + n) : std::vector<std::uint8_t>{};
    }

   private:
    Stmt& check(int rc) {
      if (rc != SQLITE_OK) im_.fail(doing_, rc);
      return *this;
    }
    const Impl& im_;
    const char* doing_;
    sqlite3_stmt* s_ = nullptr;
  };

  // BEGIN IMMEDIATE (take the write lock up front) ... COMMIT, rolled back unless committed.
  class Txn {
   public:
    Txn(const Impl& im, const char* doing) : im_(im), doing_(doing) {
      im.exec("BEGIN IMMEDIATE", doing);
    }
    void commit() {
      im_.exec("COMMIT", doing_);
      done_ = true;
    }
    ~Txn() {
      if (!done_) sqlite3_exec(im_.db, "ROLLBACK", nullptr, nullptr, nullptr);
    }
    Txn(const Txn&) = delete;
    Txn& operator=(const Txn&) = delete;

   private:
    const Impl& im_;
    const char* doing_;
    bool done_ = false;
  };

  std::int64_t pragma_int(const char* sql, const char* doing) const {
    Stmt s(*this, sql, doing);
    return s.step() ? s.i64(0) : 0;
  }

  // Brings a library at `from` to kLibrarySchemaVersion; from == 0 means an empty file.
  // Runs inside the caller's transaction.
  void migrate(std::int64_t from) const {
    for (std::int64_t v = from; v < kLibrarySchemaVersion; ++v)
      exec(kMigrations[v], "upgrading the schema");
    if (from == 0)
      exec(("PRAGMA application_id = " + std::to_string(kLibraryApplicationId)).c_str(),
           "creating the library");
    exec(("PRAGMA user_version = " + std::to_string(kLibrarySchemaVersion)).c_str(),
         "upgrading the schema");
  }

  static ModelRecord read_record(const Stmt& s) {
    ModelRecord r;
    r.id = s.i64(0);
    r.path = s.text(1);
    r.hash = s.text(2);
    r.class_name = s.text(3);
    r.faces = static_cast<int>(s.i64(4));
    r.vertices = static_cast<int>(s.i64(5));
    r.transform.scale = static_cast<float>(s.real(6));
    r.transform.translation =
        Vec3(static_cast<float>(s.real(7)), static_cast<float>(s.real(8)),
             static_cast<float>(s.real(9)));
    r.file_size = s.i64(10);
    r.mtime_ns = s.i64(11);
    r.indexed_at = s.i64(12);
    return r;
  }

  void insert_blobs(std::int64_t id, const BlobMap& blobs) const {
    for (const auto& [kind, data] : blobs) {
      Stmt s(*this,
             "INSERT INTO blobs(model_id, kind, data) VALUES(?, ?, ?) "
             "ON CONFLICT(model_id, kind) DO UPDATE SET data = excluded.data",
             "writing a blob");
      s.bind(1, id).bind(2, kind).bind(3, data).run();
      hook("blob");
    }
  }

  // Checks that the open database is an Inspire library this build reads, and creates or
  // upgrades its schema when opened for writing (under a write transaction, re-checking what
  // another process may have done meanwhile). An older schema opened read-only is read as it is
  // from kOldestReadableSchemaVersion on, refused before it.
  void check_and_upgrade_schema(const fs::path& path, bool rw, const char* doing) {
    std::int64_t app = pragma_int("PRAGMA application_id", doing);
    std::int64_t version = pragma_int("PRAGMA user_version", doing);
    auto is_empty = [&] {
      return app == 0 && version == 0 &&
             pragma_int("SELECT count(*) FROM sqlite_master", doing) == 0;
    };
    auto check_ours = [&] {
      if (app != kLibraryApplicationId)
        not_ours(path, "an SQLite database with application_id " +
                           hex32(static_cast<std::uint32_t>(app)));
      if (version > kLibrarySchemaVersion) too_new(path, version);
    };
    const bool empty = is_empty();
    if (!empty) check_ours();

    if (empty || version < kLibrarySchemaVersion) {
      if (!rw && !empty && version >= kOldestReadableSchemaVersion) {
        // Read as it is: what later versions added only the indexer uses.
      } else if (!rw) {
        if (empty) not_ours(path, "the database is empty");
        throw InputError("library " + quoted(path) + " has schema version " +
                         std::to_string(version) + ", older than this build's (" +
                         std::to_string(kLibrarySchemaVersion) +
                         "); open it for writing once (inspire index) to upgrade it");
      } else {
        if (empty)  // only takes effect before the first page is written
          exec(("PRAGMA page_size = " + std::to_string(kPageSize)).c_str(), doing);
        Txn txn(*this, empty ? "cannot create" : "upgrading the schema");
        // Another process may have created or upgraded it while we waited for the lock.
        app = pragma_int("PRAGMA application_id", doing);
        version = pragma_int("PRAGMA user_version", doing);
        const bool still_empty = is_empty();
        if (!still_empty) check_ours();
        if (still_empty || version < kLibrarySchemaVersion) migrate(still_empty ? 0 : version);
        txn.commit();
      }
    }
  }
};

#define INSPIRE_MODEL_COLUMNS \
  "id, path, hash, class, faces, vertices, scale, tx, ty, tz, file_size, mtime_ns, indexed_at"

LibraryStore::LibraryStore(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LibraryStore::LibraryStore(LibraryStore&&) noexcept = default;
LibraryStore& LibraryStore::operator=(LibraryStore&&) noexcept = default;
LibraryStore::~LibraryStore() = default;

LibraryStore LibraryStore::open(const fs::path& path, OpenMode mode) {
  const bool rw = mode == OpenMode::kReadWrite;
  const bool existed = check_before_open(path, rw);

  auto im = std::make_unique<Impl>();
  im->path = path;
  im->read_only = !rw;
  const int flags = (rw ? SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE : SQLITE_OPEN_READONLY) |
                    SQLITE_OPEN_NOMUTEX | SQLITE_OPEN_EXRESCODE;
  // If we create the file and then fail, take it (and its companions) away again.
  struct Cleanup {
    fs::path path;
    bool armed;
    ~Cleanup() {
      if (!armed) return;
      std::error_code e;
      for (const char* suffix : {"", "-journal", "-wal", "-shm"})
        fs::remove(path.string() + suffix, e);
    }
  } cleanup{path, !existed};

  const int orc = sqlite3_open_v2(path.c_str(), &im->db, flags, nullptr);
  const char* doing = rw ? (existed ? "cannot open for writing" : "cannot create") : "cannot open";
  try {
    if (orc != SQLITE_OK) im->fail(doing, orc);
    if (rw && sqlite3_db_readonly(im->db, "main") == 1)
      throw InputError("cannot write library " + quoted(path) + ": the file is read-only");
    sqlite3_busy_timeout(im->db, kBusyTimeoutMs);
    im->exec("PRAGMA foreign_keys = ON", doing);

    im->check_and_upgrade_schema(path, rw, doing);

    if (rw) {
      // The rollback journal made creation atomic; from here on WAL does (and lets
      // readers run beside the writer). Stays in the file for later openers.
      im->exec("PRAGMA journal_mode = WAL", doing);
      im->exec("PRAGMA synchronous = NORMAL", doing);
    }
  } catch (...) {
    im.reset();  // close before the cleanup removes the files
    throw;
  }
  cleanup.armed = false;
  return LibraryStore(std::move(im));
}

const fs::path& LibraryStore::path() const { return impl_->path; }
bool LibraryStore::read_only() const { return impl_->read_only; }

std::int64_t LibraryStore::put_model(const ModelRecord& rec, const BlobMap& blobs, Stamp stamp) {
  Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  im.require_writable();
  if (rec.path.empty()) throw std::invalid_argument("put_model: empty model path");
  for (const auto& kv : blobs)
    if (kv.first.empty()) throw std::invalid_argument("put_model: empty blob kind");

  Impl::Txn txn(im, "writing a model");
  std::int64_t id = 0;
  {
    Impl::Stmt s(im, "SELECT id FROM models WHERE path = ?", "writing a model");
    s.bind(1, rec.path);
    if (s.step()) id = s.i64(0);
  }
  const auto& t = rec.transform.translation;
  const std::int64_t indexed_at = stamp == Stamp::kAsGiven ? rec.indexed_at : now_unix();
  if (id != 0) {
    Impl::Stmt del(im, "DELETE FROM blobs WHERE model_id = ?", "writing a model");
    del.bind(1, id).run();
    im.hook("deleted");
    Impl::Stmt s(im,
                 "UPDATE models SET hash = ?, class = ?, faces = ?, vertices = ?, scale = ?, "
                 "tx = ?, ty = ?, tz = ?, file_size = ?, mtime_ns = ?, indexed_at = ? "
                 "WHERE id = ?",
                 "writing a model");
    s.bind(1, rec.hash).bind(2, rec.class_name).bind(3, std::int64_t{rec.faces});
    s.bind(4, std::int64_t{rec.vertices}).bind(5, double{rec.transform.scale});
    s.bind(6, double{t.x()}).bind(7, double{t.y()}).bind(8, double{t.z()});
    s.bind(9, rec.file_size).bind(10, rec.mtime_ns).bind(11, indexed_at).bind(12, id);
    s.run();
  } else {
    Impl::Stmt s(im,
                 "INSERT INTO models(path, hash, class, faces, vertices, scale, tx, ty, tz, "
                 "file_size, mtime_ns, indexed_at) VALUES(?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                 "writing a model");
    s.bind(1, rec.path).bind(2, rec.hash).bind(3, rec.class_name);
    s.bind(4, std::int64_t{rec.faces}).bind(5, std::int64_t{rec.vertices});
    s.bind(6, double{rec.transform.scale});
    s.bind(7, double{t.x()}).bind(8, double{t.y()}).bind(9, double{t.z()});
    s.bind(10, rec.file_size).bind(11, rec.mtime_ns).bind(12, indexed_at);
    s.run();
    id = sqlite3_last_insert_rowid(im.db);
  }
  im.hook("row");
  im.insert_blobs(id, blobs);
  {
    Impl::Stmt s(im, "DELETE FROM failures WHERE path = ?", "writing a model");
    s.bind(1, rec.path).run();
  }
  txn.commit();
  return id;
}

void LibraryStore::record_failure(const FailureRecord& failure, Stamp stamp) {
  Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  im.require_writable();
  if (failure.path.empty()) throw std::invalid_argument("record_failure: empty path");
  Impl::Stmt s(im,
               "INSERT INTO failures(path, hash, message, failed_at) VALUES(?, ?, ?, ?) "
               "ON CONFLICT(path) DO UPDATE SET hash = excluded.hash, message = excluded.message, "
               "failed_at = excluded.failed_at",
               "recording a failed file");
  s.bind(1, failure.path).bind(2, failure.hash).bind(3, failure.message);
  s.bind(4, stamp == Stamp::kAsGiven ? failure.failed_at : now_unix()).run();
}

bool LibraryStore::clear_failure(const std::string& path) {
  Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  im.require_writable();
  Impl::Stmt s(im, "DELETE FROM failures WHERE path = ?", "clearing a failed file");
  s.bind(1, path).run();
  return sqlite3_changes64(im.db) > 0;
}

std::vector<FailureRecord> LibraryStore::failures() const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  std::vector<FailureRecord> out;
  if (im.pragma_int("PRAGMA user_version", "reading failed files") < 2) return out;  // older library
  Impl::Stmt s(im, "SELECT path, hash, message, failed_at FROM failures ORDER BY path", "reading failed files");
  while (s.step()) out.push_back({s.text(0), s.text(1), s.text(2), s.i64(3)});
  return out;
}

bool LibraryStore::add_blobs(std::int64_t model_id, const BlobMap& blobs, const std::vector<std::string>& remove) {
  Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  im.require_writable();
  for (const auto& kv : blobs)
    if (kv.first.empty()) throw std::invalid_argument("add_blobs: empty blob kind");
  Impl::Txn txn(im, "writing blobs");
  {
    Impl::Stmt s(im, "SELECT 1 FROM models WHERE id = ?", "writing blobs");
    s.bind(1, model_id);
    if (!s.step()) return false;
  }
  im.insert_blobs(model_id, blobs);
  for (const std::string& kind : remove) {
    Impl::Stmt s(im, "DELETE FROM blobs WHERE model_id = ? AND kind = ?", "removing blobs");
    s.bind(1, model_id).bind(2, kind).run();
  }
  txn.commit();
  return true;
}

std::int64_t LibraryStore::reclaim_free_space(double min_free_share) {
  Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  im.require_writable();
  const std::int64_t pages = im.pragma_int("PRAGMA page_count", "reading the file size");
  const std::int64_t free_pages = im.pragma_int("PRAGMA freelist_count", "reading the file size");
  if (pages <= 0 || static_cast<double>(free_pages) < min_free_share * static_cast<double>(pages)) return 0;
  const std::int64_t page = im.pragma_int("PRAGMA page_size", "reading the file size");
  im.exec("VACUUM", "compacting the file");
  return (pages - im.pragma_int("PRAGMA page_count", "reading the file size")) * page;
}

std::int64_t LibraryStore::remove_blob_kind(const std::string& kind) {
  Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  im.require_writable();
  Impl::Txn txn(im, "removing blobs");
  {
    Impl::Stmt s(im, "DELETE FROM blobs WHERE kind = ?", "removing blobs");
    s.bind(1, kind).run();
  }
  const std::int64_t n = sqlite3_changes64(im.db);
  txn.commit();
  return n;
}

bool LibraryStore::remove_model(const std::string& path) {
  Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  im.require_writable();
  Impl::Txn txn(im, "removing a model");
  {
    Impl::Stmt s(im, "DELETE FROM models WHERE path = ?", "removing a model");
    s.bind(1, path).run();  // blobs go with it (ON DELETE CASCADE)
  }
  const bool removed = sqlite3_changes64(im.db) > 0;
  txn.commit();
  return removed;
}

void LibraryStore::meta_set(const std::string& key, const std::string& value) {
  Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  im.require_writable();
  Impl::Stmt s(im,
               "INSERT INTO meta(key, value) VALUES(?, ?) "
               "ON CONFLICT(key) DO UPDATE SET value = excluded.value",
               "writing a setting");
  s.bind(1, key).bind(2, value).run();
}

void LibraryStore::put_library_blob(const std::string& kind, const std::vector<std::uint8_t>& data) {
  Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  im.require_writable();
  if (kind.empty()) throw std::invalid_argument("put_library_blob: empty kind");
  Impl::Stmt s(im,
               "INSERT INTO library_blobs(kind, data, made_at) VALUES(?, ?, ?) "
               "ON CONFLICT(kind) DO UPDATE SET data = excluded.data, made_at = excluded.made_at",
               "writing a library blob");
  s.bind(1, kind).bind(2, data).bind(3, now_unix()).run();
}

bool LibraryStore::remove_library_blob(const std::string& kind) {
  Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  im.require_writable();
  Impl::Stmt s(im, "DELETE FROM library_blobs WHERE kind = ?", "removing a library blob");
  s.bind(1, kind).run();
  return sqlite3_changes64(im.db) > 0;
}

std::optional<std::vector<std::uint8_t>> LibraryStore::get_library_blob(const std::string& kind) const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  if (im.pragma_int("PRAGMA user_version", "reading a library blob") < 3) return std::nullopt;  // older library
  Impl::Stmt s(im, "SELECT data FROM library_blobs WHERE kind = ?", "reading a library blob");
  s.bind(1, kind);
  if (!s.step()) return std::nullopt;
  return s.blob(0);
}

BlobMap LibraryStore::get_blobs(std::int64_t model_id) const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  Impl::Stmt s(im, "SELECT kind, data FROM blobs WHERE model_id = ? ORDER BY kind", "reading blobs");
  s.bind(1, model_id);
  BlobMap out;
  while (s.step()) out.emplace(s.text(0), s.blob(1));
  return out;
}

std::vector<ModelRecord> LibraryStore::models() const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  Impl::Stmt s(im, "SELECT " INSPIRE_MODEL_COLUMNS " FROM models ORDER BY id", "reading models");
  std::vector<ModelRecord> out;
  while (s.step()) out.push_back(Impl::read_record(s));
  return out;
}

std::int64_t LibraryStore::model_count() const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  return im.pragma_int("SELECT count(*) FROM models", "reading models");
}

std::optional<ModelRecord> LibraryStore::find_by_path(const std::string& path) const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  Impl::Stmt s(im, "SELECT " INSPIRE_MODEL_COLUMNS " FROM models WHERE path = ?",
               "reading a model");
  s.bind(1, path);
  if (!s.step()) return std::nullopt;
  return Impl::read_record(s);
}

std::optional<ModelRecord> LibraryStore::find_by_id(std::int64_t id) const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  Impl::Stmt s(im, "SELECT " INSPIRE_MODEL_COLUMNS " FROM models WHERE id = ?",
               "reading a model");
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return Impl::read_record(s);
}

std::optional<std::vector<std::uint8_t>> LibraryStore::get_blob(std::int64_t model_id,
                                                                const std::string& kind) const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  Impl::Stmt s(im, "SELECT data FROM blobs WHERE model_id = ? AND kind = ?", "reading a blob");
  s.bind(1, model_id).bind(2, kind);
  if (!s.step()) return std::nullopt;
  return s.blob(0);
}

std::vector<std::string> LibraryStore::blob_kinds(std::int64_t model_id) const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  Impl::Stmt s(im, "SELECT kind FROM blobs WHERE model_id = ? ORDER BY kind", "reading blobs");
  s.bind(1, model_id);
  std::vector<std::string> out;
  while (s.step()) out.push_back(s.text(0));
  return out;
}

std::vector<ModelBlob> LibraryStore::load_blobs(const std::string& kind) const {
  std::vector<ModelBlob> out;
  for_each_blob(kind, [&](std::int64_t id, const std::uint8_t* p, std::size_t n) {
    out.push_back({id, n ? std::vector<std::uint8_t>(p, p + n) : std::vector<std::uint8_t>{}});
  });
  return out;
}

void LibraryStore::for_each_blob(
    const std::string& kind,
    const std::function<void(std::int64_t, const std::uint8_t*, std::size_t)>& fn) const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  Impl::Stmt s(im, "SELECT model_id, data FROM blobs WHERE kind = ? ORDER BY model_id",
               "reading blobs");
  s.bind(1, kind);
  while (s.step()) {
    std::size_t n = 0;
    const std::uint8_t* p = s.blob(1, &n);
    fn(s.i64(0), p, n);
  }
}

std::vector<std::int64_t> LibraryStore::models_without(const std::string& kind) const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  Impl::Stmt s(im,
               "SELECT id FROM models WHERE NOT EXISTS "
               "(SELECT 1 FROM blobs WHERE blobs.model_id = models.id AND blobs.kind = ?) "
               "ORDER BY id",
               "reading models");
  s.bind(1, kind);
  std::vector<std::int64_t> out;
  while (s.step()) out.push_back(s.i64(0));
  return out;
}

std::optional<std::string> LibraryStore::meta_get(const std::string& key) const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  Impl::Stmt s(im, "SELECT value FROM meta WHERE key = ?", "reading a setting");
  s.bind(1, key);
  if (!s.step()) return std::nullopt;
  return s.text(0);
}

std::map<std::string, std::string> LibraryStore::meta_all() const {
  const Impl& im = *impl_;
  std::lock_guard lock(im.mu);
  Impl::Stmt s(im, "SELECT key, value FROM meta", "reading settings");
  std::map<std::string, std::string> out;
  while (s.step()) out.emplace(s.text(0), s.text(1));
  return out;
}

void LibraryStore::set_fault_hook_for_testing(std::function<void(const char*)> hook) {
  std::lock_guard lock(impl_->mu);
  impl_->fault_hook = std::move(hook);
}

std::vector<std::uint8_t> floats_to_blob(const float* data, std::size_t count) {
  std::vector<std::uint8_t> out(count * 4);
  if constexpr (std::endian::native == std::endian::little) {
    if (count) std::memcpy(out.data(), data, count * 4);
    return out;
  }
  for (std::size_t i = 0; i < count; ++i) {
    std::uint32_t u = std::bit_cast<std::uint32_t>(data[i]);
    for (int b = 0; b < 4; ++b) out[4 * i + b] = static_cast<std::uint8_t>(u >> (8 * b));
  }
  return out;
}

std::vector<float> blob_to_floats(const std::uint8_t* data, std::size_t size) {
  if (size % 4 != 0)
    throw InputError("damaged library blob: " + std::to_string(size) +
                     " bytes is not a whole number of floats");
  std::vector<float> out(size / 4);
  if constexpr (std::endian::native == std::endian::little) {
    if (size) std::memcpy(out.data(), data, size);
    return out;
  }
  for (std::size_t i = 0; i < out.size(); ++i) {
    std::uint32_t u = 0;
    for (int b = 0; b < 4; ++b) u |= std::uint32_t{data[4 * i + b]} << (8 * b);
    out[i] = std::bit_cast<float>(u);
  }
  return out;
}

}  // namespace inspire
