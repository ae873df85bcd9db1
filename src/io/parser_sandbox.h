// Crash isolation for mesh parsing: a pool of worker processes (the `inspire-mesh-worker`
// executable beside the running program) that run parse_mesh_file on behalf of load_mesh. A
// worker has an address-space limit, each request a time limit; a worker that crashes, aborts,
// runs out of memory or time costs that one file an InputError, and the next request gets a
// fresh worker. Workers are reused across files, so indexing a folder does not pay a process
// per model; they exit by themselves when the parent goes (their socket closes).
#pragma once

#include <condition_variable>
#include <cstddef>
#include <filesystem>
#include <memory>
#include <mutex>
#include <vector>

#include "io/load_mesh.h"

namespace inspire {

class MeshWorker;  // one worker process and our end of its socket (parser_sandbox.cpp)

// Owns up to `max_workers` worker processes of one executable, spawned on demand and kept for
// reuse while they stay healthy. Thread-safe: each parse takes a worker of its own (waiting
// while all are busy). Destroying the pool ends its workers.
class MeshParserPool {
 public:
  MeshParserPool(std::filesystem::path worker_executable, unsigned max_workers);
  ~MeshParserPool();
  MeshParserPool(const MeshParserPool&) = delete;
  MeshParserPool& operator=(const MeshParserPool&) = delete;

  // As parse_mesh_in_worker, in this pool's workers.
  LoadMeshResult parse(const std::filesystem::path& path, const LoadMeshOptions& options);
  // Worker processes started so far (a figure: a healthy run reuses them).
  std::size_t workers_started() const;

 private:
  std::unique_ptr<MeshWorker> acquire(std::size_t memory_limit_mb);
  void release(std::unique_ptr<MeshWorker> worker);

  std::filesystem::path exe_;
  unsigned cap_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::unique_ptr<MeshWorker>> idle_;
  unsigned alive_ = 0;          // idle plus in use
  std::size_t started_ = 0;
};

// Parses `path` in a worker process of the process-wide pool (mesh_worker_executable(), as
// many workers as hardware threads) with options.time_limit_s and options.memory_limit_mb.
// Throws InputError naming the file for every refusal (the parser's own, a crash with its
// signal, a time-out, memory exhaustion), and std::runtime_error when no worker can be
// started (the worker executable missing). Thread-safe: concurrent calls use different
// workers, up to the machine's hardware threads at once (more calls wait).
LoadMeshResult parse_mesh_in_worker(const std::filesystem::path& path, const LoadMeshOptions& options);

// The worker executable: $INSPIRE_MESH_WORKER when set, else `inspire-mesh-worker` in the
// folder of the running executable.
std::filesystem::path mesh_worker_executable();

// The worker's side: serves parse requests read from `fd` (a connected stream socket) until
// it closes, answering each on the same socket. Returns the process exit code. Used by the
// worker executable's main only.
int serve_mesh_worker(int fd);

}  // namespace inspire
