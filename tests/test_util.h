// Helpers shared by the tests: tiny meshes built in code, and the location of shared data.
#pragma once

#include <filesystem>
#include <optional>

#include "core/mesh.h"

namespace inspire::test {

// Axis-aligned box [lo, hi], 12 triangles, outward-facing.
Mesh make_box(const Vec3& lo, const Vec3& hi);
// Icosphere of radius r centred at c, `subdiv` Loop-style subdivisions of an icosahedron
// (20 * 4^subdiv faces), outward-facing.
Mesh make_sphere(const Vec3& c, float r, int subdiv);
// Concatenates b onto a (a soup of both), keeping face_node per part.
Mesh merge(const Mesh& a, const Mesh& b);
// The unpacked labeled library (build/data/lpsb), unpacking ../shared/data/lpsb-dev.tar.zst
// into the build tree when needed; nullopt when the archive is absent.
std::optional<std::filesystem::path> lpsb_dir();
// A folder of symbolic links to the first `per_class` models of every class of the labeled
// library (with their label files and segmentations), for small real-data checks; nullopt
// when the data is absent.
std::optional<std::filesystem::path> lpsb_subset(int per_class);

}  // namespace inspire::test
