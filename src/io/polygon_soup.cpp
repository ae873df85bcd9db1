#include "io/polygon_soup.h"

#include <algorithm>
#include <bit>
#include <cstring>
#include <unordered_map>
#include <utility>

#include "core/error.h"

namespace inspire {
namespace {

struct Key {
  float x, y, z;
  bool operator==(const Key& o) const { return x == o.x && y == o.y && z == o.z; }
};

struct KeyHash {
  std::size_t operator()(const Key& k) const {
    // + 0.0f turns -0 into 0, so coordinates that compare equal hash alike.
    const std::uint64_t a = std::bit_cast<std::uint32_t>(k.x + 0.0f);
    const std::uint64_t b = std::bit_cast<std::uint32_t>(k.y + 0.0f);
    const std::uint64_t c = std::bit_cast<std::uint32_t>(k.z + 0.0f);
    std::uint64_t h = (a << 32 | b) * 0x9E3779B97F4A7C15ull;
    h ^= (c + 0x165667B19E3779F9ull + (h << 6) + (h >> 2)) * 0xC2B2AE3D27D4EB4Full;
    return static_cast<std::size_t>(h ^ (h >> 31));
  }
};

}  // namespace

FanTriangulator::FanTriangulator(std::string format, std::int64_t num_vertices, long long max_faces)
    : format_(std::move(format)), num_vertices_(num_vertices), max_faces_(max_faces) {}

void FanTriangulator::corner(std::int64_t v) {
  if (v < 0 || v >= num_vertices_)
    throw InputError(format_ + " face " + std::to_string(face_) + " refers to vertex " + std::to_string(v) +
                     "; the file has " + std::to_string(num_vertices_) + " vertices");
  const int i = static_cast<int>(v);
  if (corners_ == 0) {
    first_ = i;
  } else if (corners_ >= 2) {
    if (static_cast<long long>(tris_.size() / 3) >= max_faces_)
      throw InputError(format_ + " mesh has more than " + std::to_string(max_faces_) + " faces");
    tris_.push_back(first_);
    tris_.push_back(prev_);
    tris_.push_back(i);
  }
  prev_ = i;
  ++corners_;
}

void FanTriangulator::end_face() {
  if (corners_ < 3) ++dropped_;
  ++face_;
}

TriangleMesh build_triangle_mesh(const std::vector<float>& xyz, const FanTriangulator& faces, bool weld) {
  const std::vector<int>& tris = faces.triangles();
  TriangleMesh out;
  out.dropped_faces = faces.dropped();
  out.F.resize(static_cast<Eigen::Index>(tris.size() / 3), 3);
  if (!weld) {
    out.V.resize(static_cast<Eigen::Index>(xyz.size() / 3), 3);
    if (!xyz.empty()) std::memcpy(out.V.data(), xyz.data(), xyz.size() * sizeof(float));
    if (!tris.empty()) std::memcpy(out.F.data(), tris.data(), tris.size() * sizeof(int));
    return out;
  }
  // In file order, each vertex a triangle uses maps to the first such vertex with its coordinates.
  std::vector<int> remap(xyz.size() / 3, -1);
  for (int v : tris) remap[static_cast<std::size_t>(v)] = 0;
  std::unordered_map<Key, int, KeyHash> first_at;
  first_at.reserve(std::min(remap.size(), tris.size()));
  std::vector<float> kept;
  kept.reserve(std::min(xyz.size(), 3 * tris.size()));
  for (std::size_t v = 0; v < remap.size(); ++v) {
    if (remap[v] < 0) continue;  // no triangle uses it
    const Key k{xyz[3 * v], xyz[3 * v + 1], xyz[3 * v + 2]};
    const auto [it, fresh] = first_at.try_emplace(k, static_cast<int>(kept.size() / 3));
    if (fresh) kept.insert(kept.end(), {k.x, k.y, k.z});
    remap[v] = it->second;
  }
  for (std::size_t c = 0; c < tris.size(); ++c) out.F.data()[c] = remap[static_cast<std::size_t>(tris[c])];
  out.V.resize(static_cast<Eigen::Index>(kept.size() / 3), 3);
  if (!kept.empty()) std::memcpy(out.V.data(), kept.data(), kept.size() * sizeof(float));
  return out;
}

}  // namespace inspire
