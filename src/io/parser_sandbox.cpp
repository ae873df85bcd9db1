#include "io/parser_sandbox.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "core/error.h"
#include "io/parse_mesh.h"

extern char** environ;

namespace inspire {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kWorkerFd = 3;                         // the worker's end of the socket
constexpr std::uint64_t kMaxMessage = 4ull << 30;    // larger answers are refused as corrupt

// ---- wire format: little-endian host order on both sides (same machine, same build) ----

struct Writer {
  std::string buf;
  template <class T>
  void pod(const T& v) {
    buf.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void str(const std::string& s) {
    pod(static_cast<std::uint32_t>(s.size()));
    buf += s;
  }
  void bytes(const void* p, std::size_t n) { buf.append(static_cast<const char*>(p), n); }
};

struct Reader {
  const std::string& buf;
  std::size_t at = 0;
  void need(std::size_t n) const {
    if (n > buf.size() - at) throw std::runtime_error("short message");
  }
  template <class T>
  T pod() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, buf.data() + at, sizeof(T));
    at += sizeof(T);
    return v;
  }
  std::string str() {
    const auto n = pod<std::uint32_t>();
    need(n);
    std::string s = buf.substr(at, n);
    at += n;
    return s;
  }
  void bytes(void* p, std::size_t n) {
    need(n);
    std::memcpy(p, buf.data() + at, n);
    at += n;
  }
};

// Sends one framed message (u64 length, then the payload). False when the peer is gone.
bool send_message(int fd, const std::string& payload) {
  std::string framed;
  framed.reserve(payload.size() + 8);
  const std::uint64_t n = payload.size();
  framed.append(reinterpret_cast<const char*>(&n), 8);
  framed += payload;
  std::size_t off = 0;
  while (off < framed.size()) {
    const ssize_t w = ::send(fd, framed.data() + off, framed.size() - off, MSG_NOSIGNAL);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    off += static_cast<std::size_t>(w);
  }
  return true;
}

enum class RecvStatus { kOk, kClosed, kTimeout };

// Reads exactly n bytes into out, waiting until `deadline` (Clock::time_point::max(): forever).
RecvStatus recv_exact(int fd, char* out, std::size_t n, Clock::time_point deadline) {
  std::size_t got = 0;
  while (got < n) {
    if (deadline != Clock::time_point::max()) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) return RecvStatus::kTimeout;
      pollfd p{fd, POLLIN, 0};
      const int r = ::poll(&p, 1, static_cast<int>(std::min<long long>(left, 1'000'000)));
      if (r < 0 && errno == EINTR) continue;
      if (r == 0) continue;  // re-checks the deadline
      if (r < 0) return RecvStatus::kClosed;
    }
    const ssize_t k = ::recv(fd, out + got, n - got, 0);
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) return RecvStatus::kClosed;
    got += static_cast<std::size_t>(k);
  }
  return RecvStatus::kOk;
}

RecvStatus recv_message(int fd, std::string& out, Clock::time_point deadline) {
  std::uint64_t n = 0;
  RecvStatus s = recv_exact(fd, reinterpret_cast<char*>(&n), 8, deadline);
  if (s != RecvStatus::kOk) return s;
  if (n > kMaxMessage) return RecvStatus::kClosed;
  out.assign(static_cast<std::size_t>(n), '\0');
  return recv_exact(fd, out.data(), out.size(), deadline);
}

// Request: path, companions, join flag, max faces. Answer: u8 0 + mesh, or u8 1 + message.
std::string encode_request(const fs::path& path, const LoadMeshOptions& o) {
  Writer w;
  w.str(path.string());
  w.pod(static_cast<std::uint8_t>(o.companions == CompanionFiles::kNone ? 1 : 0));
  w.pod(static_cast<std::uint8_t>(o.join_identical_vertices ? 1 : 0));
  w.pod(static_cast<std::int64_t>(o.max_faces));
  return w.buf;
}

std::string encode_result(const LoadMeshResult& r) {
  Writer w;
  w.pod(std::uint8_t{0});
  w.str(r.format);
  w.pod(static_cast<std::int32_t>(r.dropped_faces));
  w.pod(static_cast<std::int8_t>(r.up_axis));
  w.pod(static_cast<std::int8_t>(r.up_sign));
  const Mesh& m = r.mesh;
  w.pod(static_cast<std::uint64_t>(m.V.rows()));
  w.bytes(m.V.data(), sizeof(float) * 3 * static_cast<std::size_t>(m.V.rows()));
  w.pod(static_cast<std::uint64_t>(m.F.rows()));
  w.bytes(m.F.data(), sizeof(int) * 3 * static_cast<std::size_t>(m.F.rows()));
  w.pod(static_cast<std::uint64_t>(m.face_node.size()));
  w.bytes(m.face_node.data(), sizeof(int) * m.face_node.size());
  w.pod(static_cast<std::uint32_t>(m.nodes.size()));
  for (const std::string& n : m.nodes) w.str(n);
  return w.buf;
}

std::string encode_error(const std::string& message) {
  Writer w;
  w.pod(std::uint8_t{1});
  w.str(message);
  return w.buf;
}

// Decodes an answer: the mesh, or (status 1) the parser's refusal thrown as InputError. Checks
// every count against the bytes and every index against its array, since a worker that
// misbehaved must not hand the caller an inconsistent mesh: such an answer returns nullopt.
std::optional<LoadMeshResult> decode_result(const std::string& buf) {
  try {
    Reader r{buf};
    if (r.pod<std::uint8_t>() != 0) {
      std::string message = r.str();
      throw InputError(message);
    }
    LoadMeshResult out;
    out.format = r.str();
    out.dropped_faces = r.pod<std::int32_t>();
    out.up_axis = r.pod<std::int8_t>();
    out.up_sign = r.pod<std::int8_t>();
    Mesh& m = out.mesh;
    const auto nv = r.pod<std::uint64_t>();
    r.need(nv * 12);
    m.V.resize(static_cast<Eigen::Index>(nv), 3);
    r.bytes(m.V.data(), nv * 12);
    const auto nf = r.pod<std::uint64_t>();
    r.need(nf * 12);
    m.F.resize(static_cast<Eigen::Index>(nf), 3);
    r.bytes(m.F.data(), nf * 12);
    const auto nn = r.pod<std::uint64_t>();
    r.need(nn * 4);
    m.face_node.resize(nn);
    r.bytes(m.face_node.data(), nn * 4);
    const auto names = r.pod<std::uint32_t>();
    for (std::uint32_t i = 0; i < names && r.at < buf.size(); ++i) m.nodes.push_back(r.str());
    const bool ok = out.up_axis >= -1 && out.up_axis <= 2 && (out.up_sign == 1 || out.up_sign == -1) && m.face_node.size() == nf && m.nodes.size() == names && r.at == buf.size() &&
                    (nf == 0 || (m.F.minCoeff() >= 0 && static_cast<std::uint64_t>(m.F.maxCoeff()) < nv)) &&
                    std::all_of(m.face_node.begin(), m.face_node.end(),
                                [&](int n) { return n >= 0 && static_cast<std::uint32_t>(n) < names; });
    if (!ok) return std::nullopt;
    return out;
  } catch (const std::runtime_error& e) {
    if (dynamic_cast<const InputError*>(&e)) throw;
    return std::nullopt;  // short message
  }
}

std::string signal_name(int sig) {
  switch (sig) {
    case SIGSEGV: return "SIGSEGV";
    case SIGABRT: return "SIGABRT";
    case SIGBUS: return "SIGBUS";
    case SIGFPE: return "SIGFPE";
    case SIGILL: return "SIGILL";
    case SIGKILL: return "SIGKILL";
    default: return "signal " + std::to_string(sig);
  }
}

// One worker process and our end of its socket. Owned by one caller at a time.
}  // namespace

class MeshWorker {
 public:
  MeshWorker(const fs::path& exe, std::size_t memory_limit_mb) : memory_limit_mb_(memory_limit_mb) {
    int sv[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0)
      throw std::runtime_error(std::string("cannot create the mesh worker's socket: ") + std::strerror(errno));
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, sv[1], kWorkerFd);  // dup2 clears close-on-exec
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    const std::string exe_s = exe.string();
    const std::string mem = std::to_string(memory_limit_mb);
    std::vector<char*> argv{const_cast<char*>(exe_s.c_str()), const_cast<char*>("--memory-mb"),
                            const_cast<char*>(mem.c_str()), nullptr};
    // Its own process group: a Ctrl-C meant for the program does not end a parse midway.
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
    posix_spawnattr_setpgroup(&attr, 0);
    // A worker executable being replaced (an upgrade or a rebuild in place) is briefly busy or
    // absent: a few tries a short while apart.
    int rc = 0;
    for (int attempt = 0; attempt < 5; ++attempt) {
      rc = ::posix_spawn(&pid_, exe_s.c_str(), &fa, &attr, argv.data(), environ);
      if (rc != ETXTBSY && rc != EACCES && rc != ENOENT) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    posix_spawnattr_destroy(&attr);
    posix_spawn_file_actions_destroy(&fa);
    ::close(sv[1]);
    if (rc != 0) {
      ::close(sv[0]);
      throw std::runtime_error("cannot start the mesh parser worker " + exe_s + ": " + std::strerror(rc));
    }
    fd_ = sv[0];
  }
  ~MeshWorker() {
    ::close(fd_);  // the worker reads end-of-file and exits
    if (!done_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  MeshWorker(const MeshWorker&) = delete;
  MeshWorker& operator=(const MeshWorker&) = delete;

  std::size_t memory_limit_mb() const { return memory_limit_mb_; }
  bool usable() const { return !done_; }

  // One request. On failure the worker is finished (usable() false) and the error says why.
  LoadMeshResult parse(const fs::path& path, const LoadMeshOptions& o) {
    const std::string where = path.string() + ": ";
    if (!send_message(fd_, encode_request(path, o))) finish_and_throw(where, false);
    const auto deadline = Clock::now() + std::chrono::milliseconds(static_cast<long long>(o.time_limit_s * 1000));
    std::string answer;
    const RecvStatus s = recv_message(fd_, answer, deadline);
    if (s == RecvStatus::kTimeout) finish_and_throw(where, true);
    if (s == RecvStatus::kClosed) finish_and_throw(where, false);
    std::optional<LoadMeshResult> r = decode_result(answer);
    if (!r) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
      done_ = true;
      throw InputError(where + "the mesh parser's answer was inconsistent; the file is refused");
    }
    return std::move(*r);
  }

 private:
  [[noreturn]] void finish_and_throw(const std::string& where, bool timed_out) {
    if (timed_out) ::kill(pid_, SIGKILL);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    done_ = true;
    if (timed_out) {
      throw InputError(where + "the mesh parser did not finish within its time limit; the file is refused");
    }
    if (WIFSIGNALED(status)) {
      const int sig = WTERMSIG(status);
      throw InputError(where + "the mesh parser crashed on this file (" + signal_name(sig) + "); the file is refused");
    }
    throw InputError(where + "the mesh parser stopped on this file (exit " + std::to_string(WEXITSTATUS(status)) +
                     "); the file is refused");
  }

  pid_t pid_ = -1;
  int fd_ = -1;
  bool done_ = false;
  std::size_t memory_limit_mb_;
};

MeshParserPool::MeshParserPool(fs::path worker_executable, unsigned max_workers)
    : exe_(std::move(worker_executable)), cap_(std::max(1u, max_workers)) {}

MeshParserPool::~MeshParserPool() = default;

std::size_t MeshParserPool::workers_started() const {
  std::lock_guard lock(mu_);
  return started_;
}

LoadMeshResult MeshParserPool::parse(const fs::path& path, const LoadMeshOptions& o) {
  std::unique_ptr<MeshWorker> w = acquire(o.memory_limit_mb);
  struct Release {
    MeshParserPool& pool;
    std::unique_ptr<MeshWorker>& w;
    ~Release() { pool.release(std::move(w)); }
  } release{*this, w};
  return w->parse(path, o);
}

std::unique_ptr<MeshWorker> MeshParserPool::acquire(std::size_t memory_limit_mb) {
  std::unique_lock lock(mu_);
  cv_.wait(lock, [&] { return alive_ < cap_ || !idle_.empty(); });
  for (auto it = idle_.begin(); it != idle_.end(); ++it) {
    if ((*it)->memory_limit_mb() == memory_limit_mb) {
      std::unique_ptr<MeshWorker> w = std::move(*it);
      idle_.erase(it);
      return w;
    }
  }
  if (alive_ >= cap_) {  // only workers of another memory limit are idle: replace one
    idle_.erase(idle_.begin());
    --alive_;
  }
  ++alive_;
  ++started_;
  lock.unlock();
  try {
    return std::make_unique<MeshWorker>(exe_, memory_limit_mb);
  } catch (...) {
    std::lock_guard relock(mu_);
    --alive_;
    cv_.notify_one();
    throw;
  }
}

void MeshParserPool::release(std::unique_ptr<MeshWorker> w) {
  std::lock_guard lock(mu_);
  if (w && w->usable()) {
    idle_.push_back(std::move(w));
  } else {
    --alive_;
  }
  cv_.notify_one();
}

fs::path mesh_worker_executable() {
  if (const char* env = std::getenv("INSPIRE_MESH_WORKER"); env && *env) return env;
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw std::runtime_error("cannot find the running executable to locate inspire-mesh-worker");
  return self.parent_path() / "inspire-mesh-worker";
}

LoadMeshResult parse_mesh_in_worker(const fs::path& path, const LoadMeshOptions& options) {
  std::error_code ec;
  // Relative paths are the caller's; the worker shares our working folder, but an absolute
  // path keeps the request independent of it.
  const fs::path abs = path.is_absolute() ? path : fs::absolute(path, ec);
  // Never destroyed: threads may still parse while the process exits; the workers go when
  // their sockets close with it.
  static MeshParserPool* const pool =
      new MeshParserPool(mesh_worker_executable(), std::max(2u, std::thread::hardware_concurrency()));
  return pool->parse(ec ? path : abs, options);
}

int serve_mesh_worker(int fd) {
  for (;;) {
    std::string request;
    if (recv_message(fd, request, Clock::time_point::max()) != RecvStatus::kOk) return 0;
    std::string answer;
    std::string shown_path;
    try {
      Reader r{request};
      const fs::path path = r.str();
      shown_path = path.string();
      LoadMeshOptions o;
      o.companions = r.pod<std::uint8_t>() ? CompanionFiles::kNone : CompanionFiles::kSameFolder;
      o.join_identical_vertices = r.pod<std::uint8_t>() != 0;
      o.max_faces = r.pod<std::int64_t>();
      o.isolate = false;
      answer = encode_result(parse_mesh_file(path, o));
    } catch (const InputError& e) {
      answer = encode_error(e.what());
    } catch (const std::bad_alloc&) {
      answer = encode_error(shown_path + ": parsing needs more memory than the parser's limit; the file is refused");
    } catch (const std::exception& e) {
      answer = encode_error(shown_path + ": the mesh parser failed (" + e.what() + ")");
    }
    if (!send_message(fd, answer)) return 0;
  }
}

}  // namespace inspire
