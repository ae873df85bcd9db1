// libFuzzer target over the product's entry point, load_mesh (io/load_mesh.h): the parser runs
// in inspire-mesh-worker (set INSPIRE_MESH_WORKER to the regular build's), so whatever a file
// does to the parser, this process must get a mesh or an InputError: a crash, hang or other
// exception here is an Inspire bug. Refusals are counted and printed at exit; with
// INSPIRE_FUZZ_CRASHERS=DIR each input that crashed the worker is kept there as a mesh file
// (up to 200), for tests/fuzz/corpus/crashers.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "core/error.h"
#include "fuzz_input.h"
#include "io/load_mesh.h"

namespace {

struct Counts {
  long long loaded = 0, refused = 0, parser_crashed = 0, timed_out = 0;
  ~Counts() {
    std::fprintf(stderr, "load_mesh_fuzz: %lld loaded, %lld refused (%lld parser crashes, %lld time-outs)\n", loaded,
                 refused, parser_crashed, timed_out);
  }
};
Counts counts;

// Whether the refusal of `path` says `what` right after "<path>: " (the worker's own words,
// not text of the file that a reader's message may quote).
bool says(const std::string& message, const std::filesystem::path& path, const char* what) {
  const std::string head = path.string() + ": " + what;
  return message.compare(0, head.size(), head) == 0;
}

void keep_crasher(const std::uint8_t* data, std::size_t size, const std::filesystem::path& input) {
  static const char* dir = std::getenv("INSPIRE_FUZZ_CRASHERS");
  static int kept = 0;
  if (!dir || kept >= 200) return;
  const std::string bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  const std::filesystem::path out =
      std::filesystem::path(dir) / ("crash-" + std::to_string(std::hash<std::string>{}(bytes)) + input.extension().string());
  std::filesystem::create_directories(out.parent_path());
  std::ofstream(out, std::ios::binary) << bytes;
  ++kept;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = inspire::fuzz::write_input(data, size);
  if (path.empty()) return 0;
  inspire::LoadMeshOptions o;
  o.companions = inspire::CompanionFiles::kNone;
  o.time_limit_s = 5;
  o.memory_limit_mb = 2048;
  try {
    (void)inspire::load_mesh(path, o);
    ++counts.loaded;
  } catch (const inspire::InputError& e) {
    ++counts.refused;
    const std::string m = e.what();
    if (says(m, path, "the mesh parser crashed")) {
      ++counts.parser_crashed;
      keep_crasher(data, size, path);
    }
    if (says(m, path, "the mesh parser did not finish")) ++counts.timed_out;
  }
  return 0;
}
