// Cheap checks of a mesh file's header against the file's size, for the formats Assimp reads
// whose header it trusts: it would allocate what a hostile GLB header declares (a chunk of
// 4 GB), and read a binary STL whose facet count does not match its size as ASCII. Run before
// Assimp sees the file.
#pragma once

#include <cstdint>
#include <string_view>

namespace inspire {

// Throws InputError (a one-line message without the file name) when the start of a file,
// `head` (its first 64 KiB, or all of it), of `file_size` bytes, is a GLB header whose chunks
// do not fit the file, or an STL that is neither a binary STL of exactly 84 + 50 x facets bytes
// nor ASCII ("solid", no NUL bytes). `format` is the lower-case extension; a GLB is also
// recognized by its "glTF" magic. Other files pass unchecked. Reentrant.
void check_mesh_header(std::string_view format, std::string_view head, std::uint64_t file_size);

}  // namespace inspire
