// Content hash of model files, so indexing can skip files whose bytes have not changed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace inspire {

// XXH64 (seed 0) of `size` bytes at `data`: a fast non-cryptographic 64-bit hash (about
// 10 GB/s on one core here). Bit-exact with the reference XXH64, so the value can be
// checked with any xxhsum tool. Not for security: it only detects changed files.
std::uint64_t xxh64(const void* data, std::size_t size, std::uint64_t seed = 0);

// xxh64 of the bytes as 16 lowercase hex digits, e.g. "ef46db3751d8e999" for no bytes.
std::string hash_bytes(const void* data, std::size_t size);

// xxh64 of a file's bytes as 16 lowercase hex digits, streamed in 1 MiB chunks (equal to
// hash_bytes of the whole content). Throws InputError naming the file when it is missing,
// a directory, or cannot be read.
std::string file_hash(const std::filesystem::path& path);

}  // namespace inspire
