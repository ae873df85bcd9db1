#include "server/client_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>

namespace inspire {
namespace fs = std::filesystem;

fs::path default_client_file_dir() {
  if (const char* r = std::getenv("XDG_RUNTIME_DIR"); r && *r) return fs::path(r) / "inspire";
  if (const char* c = std::getenv("XDG_CONFIG_HOME"); c && *c) return fs::path(c) / "inspire" / "run";
  if (const char* h = std::getenv("HOME"); h && *h) return fs::path(h) / ".config" / "inspire" / "run";
  return {};
}

namespace {

// The folder exists (made 0700 if it was missing, parents as needed), is a real folder owned
// by this user and writable by nobody else. Empty string = fine, else why not.
std::string check_dir(const fs::path& dir) {
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(dir, ec))) {
    fs::create_directories(dir.parent_path(), ec);
    if (::mkdir(dir.c_str(), 0700) != 0 && errno != EEXIST) return "cannot make " + dir.string() + ": " + std::strerror(errno);
  }
  struct stat st {};
  if (::lstat(dir.c_str(), &st) != 0) return "cannot read " + dir.string() + ": " + std::strerror(errno);
  if (!S_ISDIR(st.st_mode)) return dir.string() + " is not a folder (a symlink or a file)";
  if (st.st_uid != ::geteuid()) return dir.string() + " belongs to another user";
  if (st.st_mode & (S_IWGRP | S_IWOTH)) return dir.string() + " is writable by others";
  return "";
}

}  // namespace

ClientFile::ClientFile(const ClientFileOptions& o) {
  const fs::path dir = o.dir.empty() ? default_client_file_dir() : o.dir;
  if (dir.empty()) {
    error_ = "no folder for the client file (XDG_RUNTIME_DIR, XDG_CONFIG_HOME and HOME are unset)";
    return;
  }
  if (std::string why = check_dir(dir); !why.empty()) {
    error_ = why;
    return;
  }
  const nlohmann::json j = {{"url", o.url},   {"open_url", o.open_url},
                            {"token", o.token}, {"port", o.port}, {"pid", static_cast<long>(::getpid())}};
  const std::string text = j.dump(2) + "\n";
  const fs::path final_path = dir / ("serve-" + std::to_string(o.port) + ".json");
  const fs::path tmp = dir / (".serve-" + std::to_string(o.port) + "-" + std::to_string(::getpid()) + ".tmp");
  ::unlink(tmp.c_str());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
  if (fd < 0) {
    error_ = "cannot write " + tmp.string() + ": " + std::strerror(errno);
    return;
  }
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  const bool ok = done == text.size() && ::fchmod(fd, 0600) == 0;
  ::close(fd);
  if (!ok || ::rename(tmp.c_str(), final_path.c_str()) != 0) {
    error_ = "cannot write " + final_path.string() + ": " + std::strerror(errno);
    ::unlink(tmp.c_str());
    return;
  }
  path_ = final_path;
}

ClientFile::~ClientFile() {
  if (!path_.empty()) ::unlink(path_.c_str());
}

}  // namespace inspire
