// inspire-mesh-worker: the process load_mesh parses hostile files in (io/parser_sandbox.h).
// Started by the parser pool with its socket on fd 3; not meant to be run by hand.
#include <sys/resource.h>

#include <cstdlib>
#include <cstring>
#include <string>

#include "io/parser_sandbox.h"

int main(int argc, char** argv) {
  unsigned long long memory_mb = 0;
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], "--memory-mb") == 0) memory_mb = std::strtoull(argv[i + 1], nullptr, 10);
  const rlimit no_core{0, 0};
  setrlimit(RLIMIT_CORE, &no_core);
  if (memory_mb > 0) {
    const rlim_t bytes = static_cast<rlim_t>(memory_mb) << 20;
    const rlimit as{bytes, bytes};
    setrlimit(RLIMIT_AS, &as);
  }
  return inspire::serve_mesh_worker(3);
}
