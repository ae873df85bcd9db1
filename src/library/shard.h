// Splitting the files of one `inspire index` run over N independent tasks (`--shard K/N`,
// e.g. the tasks of a Slurm job array), each indexing its share into its own library file,
// merged afterwards (library/merge.h).
//
// A file's shard is a stable hash of its absolute, lexically normalized path (FNV-1a 64 of
// the path's bytes) modulo N: it depends on nothing else, so reruns, other task orders,
// other machines and files added later leave every file where it was. Every task must see
// the files under the same absolute path (one shared file system, one mount point).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

namespace inspire {

// Task `index` of `count` (0 <= index < count). count 0 means no sharding: every file.
struct ShardSpec {
  int index = 0;  // this task, 0-based (SLURM_ARRAY_TASK_ID, JOB_COMPLETION_INDEX, ...)
  int count = 0;  // number of tasks; 0 = not sharded
  bool sharded() const { return count > 0; }
};

// Largest accepted shard count.
inline constexpr int kMaxShards = 1000000;

// Parses "K/N" (decimal digits only, 0 <= K < N <= kMaxShards). Throws InputError with a one-
// line message saying what is wrong for anything else ("3", "4/4", "-1/4", "1/0", "a/b", ...).
ShardSpec parse_shard(const std::string& text);

// FNV-1a 64 of the absolute, lexically normalized form of `path` (relative paths are taken
// against the current directory). Pure apart from that.
std::uint64_t shard_hash(const std::filesystem::path& path);

// The shard (0..count-1) `path` belongs to; count must be >= 1.
int shard_of(const std::filesystem::path& path, int count);

// Whether `path` is in `spec`'s share (always, when not sharded).
bool in_shard(const std::filesystem::path& path, const ShardSpec& spec);

}  // namespace inspire
