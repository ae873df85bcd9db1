// Helpers shared by the tests: tiny meshes built in code, and the location of shared data.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace inspire::test {

// Axis-aligned box [lo, hi], 12 triangles, outward-facing.
Mesh make_box(const Vec3& lo, const Vec3& hi);
// Icosphere of radius r centred at c, `subdiv` Loop-style subdivisions of an icosahedron
// (20 * 4^subdiv faces), outward-facing.
Mesh make_sphere(const Vec3& c, float r, int subdiv);
// Concatenates b onto a (a soup of both), keeping face_node per part.
Mesh merge(const Mesh& a, const Mesh& b);
// The unpacked labeled library, for the tests and the benchmarks: $INSPIRE_LPSB_DIR when it
// names a folder, else build/data/lpsb, unpacking ../shared/data/lpsb-dev.tar.zst into the
// build tree when needed; nullopt when neither is there. Thread-safe.
std::optional<std::filesystem::path> lpsb_dir();
// A shared data set unpacked in the build tree: build/data/<set> ("lpsb", "shapes", "assets"),
// unpacking ../shared/data/<archive> ("assets-cc0.tar.zst", ...) when needed; nullopt when
// neither is there. Thread-safe.
std::optional<std::filesystem::path> shared_data_dir(const std::string& set, const std::string& archive);
// The class folders of a library folder (one sub-folder of models per class), sorted by name.
std::vector<std::filesystem::path> class_folders(const std::filesystem::path& library);
// The .off models of a class folder, sorted by file name (none when it does not exist).
std::vector<std::filesystem::path> off_models(const std::filesystem::path& class_folder);
// A folder of symbolic links to the first `per_class` models of every class of the labeled
// library (with their label files and segmentations), for small real-data checks; nullopt
// when the data is absent.
std::optional<std::filesystem::path> lpsb_subset(int per_class);

}  // namespace inspire::test
