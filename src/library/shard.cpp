#include "library/shard.h"

#include <stdexcept>

#include "core/error.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

// A non-negative decimal number of at most 9 digits, or -1.
long parse_count(const std::string& s) {
  if (s.empty() || s.size() > 9) return -1;
  long v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return -1;
    v = v * 10 + (c - '0');
  }
  return v;
}

}  // namespace

ShardSpec parse_shard(const std::string& text) {
  const std::string usage = "--shard '" + text + "': expected K/N with 0 <= K < N (K is 0-based, as SLURM_ARRAY_TASK_ID of --array=0-(N-1))";
  const auto slash = text.find('/');
  if (slash == std::string::npos || text.find('/', slash + 1) != std::string::npos) throw InputError(usage);
  const long k = parse_count(text.substr(0, slash));
  const long n = parse_count(text.substr(slash + 1));
  if (k < 0 || n < 0) throw InputError(usage);
  if (n == 0) throw InputError("--shard '" + text + "': N must be at least 1");
  if (n > kMaxShards) throw InputError("--shard '" + text + "': N must be at most " + std::to_string(kMaxShards));
  if (k >= n)
    throw InputError("--shard '" + text + "': K must be below N (K is 0-based: the shards of N = " + std::to_string(n) +
                     " are 0/" + std::to_string(n) + " .. " + std::to_string(n - 1) + "/" + std::to_string(n) + ")");
  return {static_cast<int>(k), static_cast<int>(n)};
}

std::uint64_t shard_hash(const fs::path& path) {
  const std::string s = fs::absolute(path).lexically_normal().string();
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

int shard_of(const fs::path& path, int count) {
  if (count < 1) throw std::invalid_argument("shard_of: count must be >= 1");
  return static_cast<int>(shard_hash(path) % static_cast<std::uint64_t>(count));
}

bool in_shard(const fs::path& path, const ShardSpec& spec) {
  return !spec.sharded() || shard_of(path, spec.count) == spec.index;
}

}  // namespace inspire
