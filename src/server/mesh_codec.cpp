#include "server/mesh_codec.h"

#include <cstdint>
#include <cstring>

#include "core/error.h"

namespace inspire {

std::string encode_mesh(const Mesh& m) {
  const std::uint32_t nv = static_cast<std::uint32_t>(m.num_vertices()), nf = static_cast<std::uint32_t>(m.num_faces());
  std::string out(12 + 12 * static_cast<std::size_t>(nv) + 12 * static_cast<std::size_t>(nf), '\0');
  std::memcpy(out.data(), "IMS1", 4);
  std::memcpy(out.data() + 4, &nv, 4);
  std::memcpy(out.data() + 8, &nf, 4);
  if (nv) std::memcpy(out.data() + 12, m.V.data(), 12 * static_cast<std::size_t>(nv));  // row-major xyz
  if (nf) std::memcpy(out.data() + 12 + 12 * static_cast<std::size_t>(nv), m.F.data(), 12 * static_cast<std::size_t>(nf));
  return out;
}

Mesh decode_mesh(const std::string& b) {
  if (b.size() < 12 || std::memcmp(b.data(), "IMS1", 4) != 0) throw InputError("mesh bytes: bad header");
  std::uint32_t nv, nf;
  std::memcpy(&nv, b.data() + 4, 4);
  std::memcpy(&nf, b.data() + 8, 4);
  if (b.size() != 12 + 12 * static_cast<std::size_t>(nv) + 12 * static_cast<std::size_t>(nf))
    throw InputError("mesh bytes: size does not match the counts");
  Mesh m;
  m.V.resize(nv, 3);
  m.F.resize(nf, 3);
  if (nv) std::memcpy(m.V.data(), b.data() + 12, 12 * static_cast<std::size_t>(nv));
  if (nf) std::memcpy(m.F.data(), b.data() + 12 + 12 * static_cast<std::size_t>(nv), 12 * static_cast<std::size_t>(nf));
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k)
      if (m.F(f, k) < 0 || m.F(f, k) >= m.num_vertices()) throw InputError("mesh bytes: index out of range");
  m.face_node.assign(nf, 0);
  m.nodes = {"mesh"};
  return m;
}

}  // namespace inspire
