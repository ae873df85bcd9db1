// The watched folder (BRIEF.md: "a watched folder so the tool picks up the artist's saves
// from their modeling package"): a background thread polls one folder's mesh files and bumps a
// file's version when its size or modification time changed and then stayed the same for one
// more poll (so a save in progress is not read half-written).
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace inspire {

struct WatchFolderOptions {
  std::filesystem::path folder;   // folder to watch (not recursive); must exist
  double interval_s = 0.5;        // poll period in seconds
};

struct WatchedFile {
  std::string name;               // file name inside the folder (no directories)
  std::int64_t mtime_ns = 0;      // last modification time seen
  std::int64_t size = 0;          // bytes
  int version = 1;                // bumps on every settled change
};

// Owns its polling thread (joined by the destructor or stop()). Thread-safe: every method may
// be called from any thread.
class WatchFolder {
 public:
  // Throws InputError when the folder does not exist or is not a folder.
  explicit WatchFolder(WatchFolderOptions options);
  ~WatchFolder();
  WatchFolder(const WatchFolder&) = delete;
  WatchFolder& operator=(const WatchFolder&) = delete;

  void stop();
  const std::filesystem::path& folder() const;
  std::vector<WatchedFile> files() const;
  // The full path of `name` when it is a plain file name of a mesh file currently in the
  // folder; nullopt for anything else (directories, "..", separators, unknown files).
  std::optional<std::filesystem::path> path_of(const std::string& name) const;
  // Blocks until the change counter exceeds `seen` or `timeout` passes or stop() is called;
  // returns the current counter (which counts settled changes since start).
  std::uint64_t wait_change(std::uint64_t seen, std::chrono::milliseconds timeout) const;
  std::uint64_t changes() const;
  bool stopped() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace inspire
