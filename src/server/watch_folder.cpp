#include "server/watch_folder.h"

#include <condition_variable>
#include <map>
#include <mutex>
#include <thread>

#include "core/error.h"
#include "io/load_mesh.h"

namespace inspire {
namespace fs = std::filesystem;

struct WatchFolder::Impl {
  WatchFolderOptions o;
  mutable std::mutex mu;
  mutable std::condition_variable cv;
  struct Entry {
    WatchedFile file;
    std::int64_t pending_mtime = 0, pending_size = -1;  // change seen, not yet settled
  };
  std::map<std::string, Entry> entries;
  std::uint64_t counter = 0;
  bool stopping = false;
  std::thread thread;

  void poll(bool first) {
    std::map<std::string, std::pair<std::int64_t, std::int64_t>> now;
    std::error_code ec;
    for (fs::directory_iterator it(o.folder, ec), end; !ec && it != end; it.increment(ec)) {
      if (!it->is_regular_file(ec) || !is_mesh_file(it->path())) continue;
      const auto t = fs::last_write_time(it->path(), ec);
      if (ec) continue;
      const auto size = static_cast<std::int64_t>(fs::file_size(it->path(), ec));
      if (ec) continue;
      now[it->path().filename().string()] = {
          std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count(), size};
    }
    std::lock_guard lock(mu);
    bool changed = false;
    std::map<std::string, bool> just_added;
    for (auto it = entries.begin(); it != entries.end();)
      if (!now.count(it->first)) it = entries.erase(it), changed = true;
      else ++it;
    for (const auto& [name, ms] : now) {
      auto it = entries.find(name);
      if (it == entries.end()) {
        Entry e;
        e.file.name = name;
        e.file.mtime_ns = ms.first;
        e.file.size = ms.second;
        if (!first) e.pending_mtime = ms.first, e.pending_size = ms.second, e.file.version = 0;
        entries.emplace(name, e);
        just_added[name] = true;
        continue;
      }
      Entry& e = it->second;
      if (ms.first == e.file.mtime_ns && ms.second == e.file.size) continue;
      if (ms.first == e.pending_mtime && ms.second == e.pending_size) {  // settled
        e.file.mtime_ns = ms.first;
        e.file.size = ms.second;
        e.file.version++;
        changed = true;
      } else {
        e.pending_mtime = ms.first, e.pending_size = ms.second;
      }
    }
    // New files settle like changes: version 0 -> 1 once stable.
    for (auto& [name, e] : entries)
      if (e.file.version == 0 && !just_added.count(name) && e.pending_mtime == now[name].first && e.pending_size == now[name].second &&
          e.file.mtime_ns == e.pending_mtime) {
        e.file.version = 1;
        changed = true;
      }
    if (changed) {
      ++counter;
      cv.notify_all();
    }
  }
};

WatchFolder::WatchFolder(WatchFolderOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->o = std::move(options);
  std::error_code ec;
  if (!fs::is_directory(impl_->o.folder, ec))
    throw InputError("watch folder " + impl_->o.folder.string() + ": does not exist or is not a folder");
  impl_->poll(true);
  impl_->thread = std::thread([this] {
    const auto period = std::chrono::milliseconds(static_cast<int>(impl_->o.interval_s * 1000));
    for (;;) {
      {
        std::unique_lock lock(impl_->mu);
        if (impl_->cv.wait_for(lock, period, [this] { return impl_->stopping; })) return;
      }
      impl_->poll(false);
    }
  });
}

WatchFolder::~WatchFolder() { stop(); }

void WatchFolder::stop() {
  {
    std::lock_guard lock(impl_->mu);
    impl_->stopping = true;
  }
  impl_->cv.notify_all();
  if (impl_->thread.joinable()) impl_->thread.join();
}

const fs::path& WatchFolder::folder() const { return impl_->o.folder; }

std::vector<WatchedFile> WatchFolder::files() const {
  std::lock_guard lock(impl_->mu);
  std::vector<WatchedFile> out;
  for (const auto& [name, e] : impl_->entries)
    if (e.file.version > 0) out.push_back(e.file);
  return out;
}

std::optional<fs::path> WatchFolder::path_of(const std::string& name) const {
  if (name.empty() || name.find('/') != std::string::npos || name.find('\\') != std::string::npos || name[0] == '.')
    return std::nullopt;
  std::lock_guard lock(impl_->mu);
  auto it = impl_->entries.find(name);
  if (it == impl_->entries.end() || it->second.file.version == 0) return std::nullopt;
  return impl_->o.folder / name;
}

std::uint64_t WatchFolder::wait_change(std::uint64_t seen, std::chrono::milliseconds timeout) const {
  std::unique_lock lock(impl_->mu);
  impl_->cv.wait_for(lock, timeout, [&] { return impl_->stopping || impl_->counter > seen; });
  return impl_->counter;
}

std::uint64_t WatchFolder::changes() const {
  std::lock_guard lock(impl_->mu);
  return impl_->counter;
}

bool WatchFolder::stopped() const {
  std::lock_guard lock(impl_->mu);
  return impl_->stopping;
}

}  // namespace inspire
