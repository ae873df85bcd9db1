// libFuzzer target over the mesh parser in process (io/parse_mesh.h): every format, our own
// readers and Assimp's, with AddressSanitizer. A crash here is a parser bug; load_mesh keeps it
// from reaching Inspire (fuzz/load_mesh_fuzz.cpp checks that), and each crasher found goes into
// tests/fuzz/corpus/crashers for the regression test.
#include <cstddef>
#include <cstdint>
#include <exception>

#include "core/error.h"
#include "fuzz_input.h"
#include "io/parse_mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = inspire::fuzz::write_input(data, size);
  if (path.empty()) return 0;
  inspire::LoadMeshOptions o;
  o.isolate = false;
  o.companions = inspire::CompanionFiles::kNone;
  o.max_faces = 2'000'000;
  try {
    (void)inspire::parse_mesh_file(path, o);
  } catch (const inspire::InputError&) {
    // A clean refusal.
  }
  return 0;  // any other exception escapes and counts as a crash
}
