#include "io/companion_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <system_error>
#include <utility>

#include "core/printable.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

std::string quoted_ref(const std::string& s) { return quoted_piece(s, 200); }

// A read-only Assimp stream over an open FILE, which it closes.
class FileStream : public Assimp::IOStream {
 public:
  explicit FileStream(std::FILE* f) : f_(f) {}
  ~FileStream() override { std::fclose(f_); }
  FileStream(const FileStream&) = delete;
  FileStream& operator=(const FileStream&) = delete;

  size_t Read(void* buffer, size_t size, size_t count) override {
    return size == 0 || count == 0 ? 0 : std::fread(buffer, size, count, f_);
  }
  size_t Write(const void*, size_t, size_t) override { return 0; }
  aiReturn Seek(size_t offset, aiOrigin origin) override {
    const int whence = origin == aiOrigin_SET ? SEEK_SET : origin == aiOrigin_CUR ? SEEK_CUR : SEEK_END;
    // Assimp passes a backward relative seek as a wrapped size_t, as DefaultIOStream expects.
    return ::fseeko(f_, static_cast<off_t>(offset), whence) == 0 ? aiReturn_SUCCESS : aiReturn_FAILURE;
  }
  size_t Tell() const override {
    const off_t at = ::ftello(f_);
    return at < 0 ? 0 : static_cast<size_t>(at);
  }
  size_t FileSize() const override {
    struct stat st {};
    return ::fstat(::fileno(f_), &st) == 0 ? static_cast<size_t>(st.st_size) : 0;
  }
  void Flush() override {}

 private:
  std::FILE* f_;
};


// True when `p` lies strictly inside `folder` (both canonical).
bool inside(const fs::path& p, const fs::path& folder) {
  auto a = folder.begin();
  auto b = p.begin();
  for (; a != folder.end(); ++a, ++b)
    if (b == p.end() || *a != *b) return false;
  return b != p.end();
}

}  // namespace

CompanionIOSystem::CompanionIOSystem(fs::path main, CompanionFiles policy)
    : main_(main.string()), policy_(policy) {
  const std::size_t slash = main_.rfind('/');
  if (slash != std::string::npos) folder_prefix_ = main_.substr(0, slash + 1);
  std::error_code ec;
  const fs::path parent = main.parent_path().empty() ? fs::path(".") : main.parent_path();
  folder_ = fs::canonical(parent, ec);
  if (ec) folder_.clear();
}

void CompanionIOSystem::refuse(std::string why) const { refusals_.push_back(std::move(why)); }

CompanionIOSystem::Verdict CompanionIOSystem::judge(const std::string& request, fs::path& resolved) const {
  const Verdict v = judge_request(request, resolved);
  recent_.push_back(request);
  if (recent_.size() > kRecent) recent_.pop_front();
  return v;
}

CompanionIOSystem::Verdict CompanionIOSystem::judge_request(const std::string& request, fs::path& resolved) const {
  std::error_code ec;
  if (request == main_ || (fs::exists(request, ec) && fs::equivalent(request, main_, ec))) {
    resolved = request;  // the file itself, by whatever name: opening it again is harmless
    return Verdict::kSelf;
  }
  const bool prefixed = !folder_prefix_.empty() && request.compare(0, folder_prefix_.size(), folder_prefix_) == 0;
  const std::string ref = prefixed ? request.substr(folder_prefix_.size()) : request;
  if (policy_ == CompanionFiles::kNone) {
    refuse("refers to another file " + quoted_ref(ref) + ", and this file may open only itself; refused");
    return Verdict::kRefused;
  }
  if (ref.empty()) return Verdict::kMissing;
  if (ref.front() == '/') {
    // Assimp's FileSystemFilter, after a failed open, retries the folder + '/' + the request or
    // pieces of it: such a retry is not a reference the file made, and it opens nothing.
    if (prefixed)
      for (const std::string& earlier : recent_)
        if (earlier != request && earlier.find(ref) != std::string::npos) return Verdict::kMissing;
    refuse("refers to the absolute path " + quoted_ref(ref) + " outside its folder; refused");
    return Verdict::kRefused;
  }
  for (const fs::path& part : fs::path(ref)) {
    if (part == "..") {
      refuse("refers to " + quoted_ref(ref) + " outside its folder; refused");
      return Verdict::kRefused;
    }
  }
  const fs::path target = fs::weakly_canonical(request, ec);
  if (ec || folder_.empty() || !inside(target, folder_)) {
    refuse("refers to " + quoted_ref(ref) + ", which leads outside its folder; refused");
    return Verdict::kRefused;
  }
  const fs::file_status st = fs::status(target, ec);
  if (!fs::exists(st)) return Verdict::kMissing;
  if (!fs::is_regular_file(st)) {
    refuse("refers to " + quoted_ref(ref) + ", which is not a regular file; refused");
    return Verdict::kRefused;
  }
  resolved = target;
  return Verdict::kAllowed;
}

bool CompanionIOSystem::Exists(const char* file) const {
  if (file == nullptr) return false;
  fs::path resolved;
  const Verdict v = judge(file, resolved);
  if (v != Verdict::kSelf && v != Verdict::kAllowed) return false;
  std::error_code ec;
  return fs::exists(resolved, ec);
}

Assimp::IOStream* CompanionIOSystem::Open(const char* file, const char* mode) {
  if (file == nullptr) return nullptr;
  const std::string request = file;
  if (mode != nullptr && std::strpbrk(mode, "wa+") != nullptr) {
    refuse("made the importer try to write " + quoted_ref(request) + "; refused");
    return nullptr;
  }
  fs::path resolved;
  const Verdict v = judge(request, resolved);
  if (v != Verdict::kSelf && v != Verdict::kAllowed) return nullptr;
  // A companion's path is canonical, so it may not be a link (one made since judge() is refused);
  // O_NONBLOCK keeps a fifo from blocking the open, and fstat decides what was opened.
  int flags = O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY;
  if (v == Verdict::kAllowed) flags |= O_NOFOLLOW;
  const int fd = ::open(resolved.c_str(), flags);
  if (fd < 0) return nullptr;
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    refuse("refers to " + quoted_ref(request) + ", which is not a regular file; refused");
    return nullptr;
  }
  std::FILE* f = ::fdopen(fd, "rb");
  if (f == nullptr) {
    ::close(fd);
    return nullptr;
  }
  return new FileStream(f);
}

void CompanionIOSystem::Close(Assimp::IOStream* stream) { delete stream; }

}  // namespace inspire
