// Helpers shared by the benchmarks (header-only: the bench targets link only the libraries).
#pragma once

#include <cstdlib>
#include <filesystem>
#include <optional>

namespace inspire::bench {

// The unpacked LPSB data: $INSPIRE_LPSB_DIR, else <exe dir>/data/lpsb, else
// <exe dir>/../build/data/lpsb; nullopt when none holds it.
inline std::optional<std::filesystem::path> lpsb_dir(const std::filesystem::path& exe_dir) {
  namespace fs = std::filesystem;
  if (const char* e = std::getenv("INSPIRE_LPSB_DIR"); e && fs::is_directory(e)) return fs::path(e);
  for (const fs::path& p : {exe_dir / "data" / "lpsb", exe_dir / ".." / "build" / "data" / "lpsb"})
    if (fs::is_directory(p / "Airplane")) return p;
  return std::nullopt;
}

}  // namespace inspire::bench
