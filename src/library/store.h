// The library store: every indexed model's record and signatures, in one SQLite file.
//
// File format (schema version 3; versions 1 and 2 are read as they are, and upgraded when
// opened for writing):
//   PRAGMA application_id = 0x494E5350 ('INSP') marks the file as ours;
//   PRAGMA user_version   = schema version (kLibrarySchemaVersion).
//   meta(key TEXT PRIMARY KEY, value TEXT)      library-level settings (sample count,
//                                               descriptor options, ...)
//   models(id, path UNIQUE, hash, class, faces, vertices, scale, tx, ty, tz,
//          file_size, mtime_ns, indexed_at)     one row per source file
//   blobs(model_id -> models.id ON DELETE CASCADE, kind, data, UNIQUE(model_id, kind))
//                                               per-model byte arrays by kind ("d3",
//                                               "d2", "samples", "segments", ...), so a
//                                               later stage adds a kind without a schema
//                                               change
//   failures(path PRIMARY KEY, hash, message, failed_at)
//                                               files the indexer could not use, with the
//                                               content hash they had: passed over until
//                                               they change (version 2)
//   library_blobs(kind TEXT PRIMARY KEY, data, made_at)
//                                               library-level byte arrays by kind, built
//                                               over all models (the re-ranking
//                                               neighbourhood graph, library/stored_graph.h)
//                                               (version 3)
// New tables or columns go in as a new entry of the migration list in store.cpp; opening
// an older library for writing upgrades it in one transaction.
//
// Crash safety: WAL journal, synchronous=NORMAL. Every write call is one transaction, so a
// process killed at any point leaves each model either as it was or as written, never
// half; the next `inspire index` run picks up where it stopped (unchanged files are
// skipped by hash). A power loss may drop the last few commits but never corrupts.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace inspire {

// 'INSP': PRAGMA application_id of every Inspire library file.
inline constexpr std::int32_t kLibraryApplicationId = 0x494E5350;
// Schema version this build writes and reads (PRAGMA user_version).
inline constexpr int kLibrarySchemaVersion = 3;
// The oldest schema a read-only open accepts as it is (later versions only added tables the
// indexer alone uses).
inline constexpr int kOldestReadableSchemaVersion = 1;

enum class OpenMode {
  kReadOnly,   // the file must exist and be an Inspire library; writes throw logic_error
  kReadWrite,  // create the file when missing (its directory must exist); upgrade old schema
};

// One indexed model (a row of `models`).
struct ModelRecord {
  std::int64_t id = 0;         // assigned by the store; stable when the same path is replaced
  std::string path;            // source file as given to the indexer (unique key)
  std::string hash;            // content hash of the source file (file_hash.h)
  std::string class_name;      // name of the source file's parent folder
  int faces = 0;               // triangle count after loading
  int vertices = 0;            // vertex count after loading
  Similarity transform;        // original coordinates -> unit cube (geometry/normalize.h)
  std::int64_t file_size = 0;  // source file size in bytes (0 = unknown)
  std::int64_t mtime_ns = 0;   // source file modification time, ns since epoch (0 = unknown)
  std::int64_t indexed_at = 0; // unix seconds of the write; set by put_model, ignored there
};

// Whether a write stamps the row with the current time or keeps the one the caller gives
// (a merge of libraries keeps each model's and failure's own time).
enum class Stamp {
  kNow,      // indexed_at / failed_at = now
  kAsGiven,  // the record's indexed_at / failed_at as given
};

// A file the indexer could not use (a row of `failures`).
struct FailureRecord {
  std::string path;           // the file, as the indexer was given it
  std::string hash;           // its content hash when it failed (file_hash.h)
  std::string message;        // why, one line
  std::int64_t failed_at = 0; // unix seconds; set by record_failure, ignored there
};

// Per-model byte arrays by kind ("d3", "segments", ...). Encoding is the caller's.
using BlobMap = std::map<std::string, std::vector<std::uint8_t>>;

// One model's blob of one kind, as returned by load_blobs.
struct ModelBlob {
  std::int64_t model_id = 0;
  std::vector<std::uint8_t> data;
};

// An open library file. Owns one SQLite connection (and so the file's locks); move-only.
// Thread-safe: every call takes an internal mutex, so any thread may read or write, and
// calls run one at a time (compute in parallel, then write). Several processes may open
// the same file: readers run beside one writer (WAL); a second writer waits up to 5 s.
// Errors from the file (missing, not ours, newer schema, unwritable, damaged, disk full)
// throw InputError whose one-line message names the file and the problem; misuse (a write
// on a read-only store, empty path or kind) throws std::logic_error / invalid_argument.
class LibraryStore {
 public:
  // Opens `path`. Before anything is written the file's 100-byte header is read directly
  // (without SQLite) to check it is an SQLite file with our application_id and a schema
  // version this build knows, so a file that is not ours is never modified, nor are
  // companion -wal/-shm files created beside it. An existing empty (0-byte) file counts
  // as a new library in kReadWrite mode. Throws InputError.
  static LibraryStore open(const std::filesystem::path& path, OpenMode mode);

  LibraryStore(LibraryStore&&) noexcept;
  LibraryStore& operator=(LibraryStore&&) noexcept;
  ~LibraryStore();

  const std::filesystem::path& path() const;
  bool read_only() const;

  // ---- writes (each one transaction; kReadWrite only) ----

  // Inserts the model, or replaces every trace of the model with the same path (its row
  // and all its blobs of every kind) by `rec` and `blobs`, atomically. rec.id is ignored, and
  // so is rec.indexed_at unless `stamp` is kAsGiven. Returns the model id (kept when
  // replacing).
  std::int64_t put_model(const ModelRecord& rec, const BlobMap& blobs, Stamp stamp = Stamp::kNow);

  // Adds or replaces blobs of the given kinds for an existing model, keeping its other
  // kinds (e.g. segments added to an old library without recomputing signatures), and
  // deletes its blobs of the kinds in `remove`, in one transaction.
  // Returns false when no model has that id.
  bool add_blobs(std::int64_t model_id, const BlobMap& blobs, const std::vector<std::string>& remove = {});

  // Gives the file's free pages back (VACUUM) when they are at least `min_free_share` of it
  // (deleted blobs leave free pages; SQLite reuses but never returns them). Needs no other
  // writer. Returns the bytes the file shrank by (0: not compacted).
  std::int64_t reclaim_free_space(double min_free_share = 0.25);

  // Deletes one kind of blob from every model (e.g. to recompute it); returns rows removed.
  std::int64_t remove_blob_kind(const std::string& kind);

  // Deletes the model and all its blobs; returns false when the path was not stored.
  bool remove_model(const std::string& path);

  // Records (or replaces) the failure of one file. put_model of the same path clears it.
  // failure.failed_at is ignored unless `stamp` is kAsGiven.
  void record_failure(const FailureRecord& failure, Stamp stamp = Stamp::kNow);
  // Forgets a file's failure; returns false when none was recorded.
  bool clear_failure(const std::string& path);

  // Sets a library-level setting (inserted or replaced).
  void meta_set(const std::string& key, const std::string& value);

  // Stores (inserts or replaces) the library-level blob of `kind`, stamped now.
  void put_library_blob(const std::string& kind, const std::vector<std::uint8_t>& data);
  // Deletes it; returns false when none was stored.
  bool remove_library_blob(const std::string& kind);

  // ---- reads ----

  // All models ordered by id (records only, no blobs).
  std::vector<ModelRecord> models() const;
  std::int64_t model_count() const;
  std::optional<ModelRecord> find_by_path(const std::string& path) const;
  std::optional<ModelRecord> find_by_id(std::int64_t id) const;

  std::optional<std::vector<std::uint8_t>> get_blob(std::int64_t model_id,
                                                    const std::string& kind) const;
  // Every blob of one model, by kind (empty when the model has none or does not exist).
  BlobMap get_blobs(std::int64_t model_id) const;
  // The kinds stored for one model, sorted.
  std::vector<std::string> blob_kinds(std::int64_t model_id) const;
  // Every model's blob of one kind in one query, ordered by model id; models without
  // that kind are absent. The bulk load for search.
  std::vector<ModelBlob> load_blobs(const std::string& kind) const;
  // As load_blobs without copies: `fn` sees each blob's bytes, valid only during the call.
  // Runs under the store's mutex: `fn` must not call this store.
  void for_each_blob(const std::string& kind,
                     const std::function<void(std::int64_t model_id, const std::uint8_t* data,
                                              std::size_t size)>& fn) const;
  // Ids of models that have no blob of `kind`, ordered (the work list of a later stage).
  std::vector<std::int64_t> models_without(const std::string& kind) const;

  // Every recorded failure, ordered by path (none for a version 1 library).
  std::vector<FailureRecord> failures() const;

  // The library-level blob of `kind`, or nullopt (always for a library older than version 3).
  std::optional<std::vector<std::uint8_t>> get_library_blob(const std::string& kind) const;

  std::optional<std::string> meta_get(const std::string& key) const;
  std::map<std::string, std::string> meta_all() const;

  // Testing seam: when set, called with a step name ("deleted", "row", "blob") between
  // the statements of a write, inside its transaction. Tests _exit() from it to simulate
  // a kill mid-write. Leave unset in production.
  void set_fault_hook_for_testing(std::function<void(const char* step)> hook);

 private:
  struct Impl;
  explicit LibraryStore(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Little-endian float array <-> blob bytes (the encoding the indexer and search share).
std::vector<std::uint8_t> floats_to_blob(const float* data, std::size_t count);
inline std::vector<std::uint8_t> floats_to_blob(const std::vector<float>& v) {
  return floats_to_blob(v.data(), v.size());
}
// Throws InputError when the size is not a multiple of 4 (a damaged blob).
std::vector<float> blob_to_floats(const std::uint8_t* data, std::size_t size);
inline std::vector<float> blob_to_floats(const std::vector<std::uint8_t>& b) {
  return blob_to_floats(b.data(), b.size());
}

}  // namespace inspire
