#include "io/header_checks.h"

#include <cstring>
#include <string>

#include "core/error.h"

namespace inspire {
namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f'; }

std::uint32_t le32(std::string_view s, std::size_t at) {
  const auto* p = reinterpret_cast<const unsigned char*>(s.data()) + at;
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 | static_cast<std::uint32_t>(p[2]) << 16 |
         static_cast<std::uint32_t>(p[3]) << 24;
}

void check_stl(std::string_view head, std::uint64_t file_size) {
  if (file_size >= 84 && head.size() >= 84) {
    const std::uint64_t n = le32(head, 80);
    if (84 + 50 * n == file_size) return;  // binary, and the count agrees
  }
  std::size_t i = 0;
  while (i < head.size() && is_space(head[i])) ++i;
  const bool solid = head.compare(i, 5, "solid") == 0;
  const bool binary_bytes = head.find('\0') != std::string_view::npos;
  if (solid && !binary_bytes) return;  // ASCII STL
  if (file_size < 84)
    throw InputError("not an STL file: too short for a binary STL (" + std::to_string(file_size) +
                     " bytes) and not ASCII (no 'solid')");
  const std::uint64_t n = le32(head, 80);
  throw InputError("binary STL header declares " + std::to_string(n) + " facets, which take " +
                   std::to_string(84 + 50 * n) + " bytes, but the file has " + std::to_string(file_size) +
                   (solid ? "" : ", and it is not ASCII STL (no 'solid')"));
}

void check_glb(std::string_view head, std::uint64_t file_size) {
  if (file_size < 20 || head.size() < 20) throw InputError("GLB file is too short for its header");
  if (head.compare(0, 4, "glTF") != 0) throw InputError("not a GLB file (no 'glTF' magic)");
  if (le32(head, 4) != 2) throw InputError("GLB version " + std::to_string(le32(head, 4)) + " is not 2");
  const std::uint64_t length = le32(head, 8);
  if (length < 20) throw InputError("GLB header declares a length of " + std::to_string(length) + " bytes, less than itself");
  if (length > file_size)
    throw InputError("GLB header declares " + std::to_string(length) + " bytes, but the file has " + std::to_string(file_size));
  const std::uint64_t json = le32(head, 12);
  if (json > length - 20)
    throw InputError("GLB JSON chunk declares " + std::to_string(json) + " bytes, more than the file holds");
  const std::uint64_t body_at = 20 + ((json + 3) & ~std::uint64_t{3});
  if (length >= body_at + 8) {
    if (head.size() < body_at + 8) return;  // the BIN chunk header is beyond what we were given
    const std::uint64_t bin = le32(head, static_cast<std::size_t>(body_at));
    if (bin > length - (body_at + 8))
      throw InputError("GLB BIN chunk declares " + std::to_string(bin) + " bytes, more than the file holds");
  }
}

}  // namespace

void check_mesh_header(std::string_view format, std::string_view head, std::uint64_t file_size) {
  if (format == "glb" || head.substr(0, 4) == "glTF") check_glb(head, file_size);  // Assimp takes the magic too
  else if (format == "stl") check_stl(head, file_size);
}

}  // namespace inspire
