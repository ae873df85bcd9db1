// The model id of an evaluation's file, for the fixed halves of the tuning protocol
// (docs/experiments/README.md): tests of even ids tune, odd ids check, or the other way round.
#pragma once

#include <cstdint>
#include <filesystem>

namespace inspire {

// The last run of digits in the file's stem ("61.off" -> 61, "m1726.ply" -> 1726,
// "D00276.ply" -> 276), or a hash of the stem when it has none. Never negative.
std::int64_t model_id_of(const std::filesystem::path& file);

}  // namespace inspire
