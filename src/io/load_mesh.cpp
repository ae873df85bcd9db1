#include "io/load_mesh.h"

#include "io/parse_mesh.h"
#include "io/parser_sandbox.h"

namespace inspire {

LoadMeshResult load_mesh(const std::filesystem::path& path, const LoadMeshOptions& options) {
  return options.isolate ? parse_mesh_in_worker(path, options) : parse_mesh_file(path, options);
}

}  // namespace inspire
