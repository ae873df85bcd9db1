// The binary mesh the web UI reads (little-endian): "IMS1", uint32 vertex count V, uint32
// face count F, V*3 float32 positions, F*3 uint32 vertex indices. Compact and parsed by the
// browser with typed arrays in place.
#pragma once

#include <string>

#include "core/mesh.h"

namespace inspire {

std::string encode_mesh(const Mesh& mesh);

// The inverse (tests). Throws InputError for truncated or inconsistent bytes.
Mesh decode_mesh(const std::string& bytes);

}  // namespace inspire
