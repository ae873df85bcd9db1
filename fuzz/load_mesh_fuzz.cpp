// libFuzzer target over the product's entry point, load_mesh (io/load_mesh.h): the parser runs
// in inspire-mesh-worker (set INSPIRE_MESH_WORKER to the regular build's), so whatever a file
// does to the parser, this process must get a mesh or an InputError: a crash, hang or other
// exception here is an Inspire bug. Workers that crashed are counted and printed at exit.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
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
    if (m.find("parser crashed") != std::string::npos) ++counts.parser_crashed;
    if (m.find("time limit") != std::string::npos) ++counts.timed_out;
  }
  return 0;
}
