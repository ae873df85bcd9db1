#include "test_util.h"

#include <cmath>
#include <cstdlib>
#include <unistd.h>

#include <algorithm>
#include <map>
#include <mutex>
#include <string>

namespace inspire::test {

Mesh make_box(const Vec3& lo, const Vec3& hi) {
  Mesh m;
  m.V.resize(8, 3);
  for (int i = 0; i < 8; ++i)
    m.V.row(i) = Vec3((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
  // Outward-facing quads split into triangles (vertex bit 0 = x, 1 = y, 2 = z).
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  m.F.resize(12, 3);
  for (int i = 0; i < 6; ++i) {
    m.F.row(2 * i) << q[i][0], q[i][1], q[i][2];
    m.F.row(2 * i + 1) << q[i][0], q[i][2], q[i][3];
  }
  m.face_node.assign(12, 0);
  m.nodes = {"box"};
  return m;
}

Mesh make_sphere(const Vec3& c, float r, int subdiv) {
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  std::vector<Vec3> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                         {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9}, {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8}, {3, 8, 9},
                                    {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int s = 0; s < subdiv; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> nf;
    for (auto& tri : f) {
      int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), cc = midpoint(tri[2], tri[0]);
      nf.push_back({tri[0], a, cc});
      nf.push_back({tri[1], b, a});
      nf.push_back({tri[2], cc, b});
      nf.push_back({a, b, cc});
    }
    f.swap(nf);
  }
  Mesh m;
  m.V.resize(static_cast<Eigen::Index>(v.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) m.V.row(static_cast<Eigen::Index>(i)) = c + r * v[i];
  m.F.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) m.F.row(static_cast<Eigen::Index>(i)) = f[i];
  m.face_node.assign(f.size(), 0);
  m.nodes = {"sphere"};
  return m;
}

Mesh merge(const Mesh& a, const Mesh& b) {
  Mesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, b.V;
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, (b.F.array() + static_cast<int>(a.V.rows())).matrix();
  m.nodes = a.nodes;
  m.nodes.insert(m.nodes.end(), b.nodes.begin(), b.nodes.end());
  m.face_node = a.face_node;
  for (int n : b.face_node) m.face_node.push_back(n + static_cast<int>(a.nodes.size()));
  return m;
}

std::optional<std::filesystem::path> shared_data_dir(const std::string& set, const std::string& archive) {
  static std::mutex mu;
  std::lock_guard<std::mutex> lock(mu);
  namespace fs = std::filesystem;
  const fs::path out = fs::path(INSPIRE_BINARY_DIR) / "data";
  const fs::path dir = out / set;
  auto unpacked = [](const fs::path& d) { return fs::is_directory(d) && !fs::is_empty(d); };
  if (unpacked(dir)) return dir;
  const fs::path tar = fs::path(INSPIRE_SOURCE_DIR) / ".." / "shared" / "data" / archive;
  if (!fs::exists(tar)) return std::nullopt;
  // Test processes run in parallel: unpack into a private folder, then rename it into place in
  // one step, so no process ever sees a half-unpacked set.
  const fs::path staging = out / ("unpack_" + set + "_" + std::to_string(::getpid()));
  fs::remove_all(staging);
  fs::create_directories(staging);
  const std::string cmd = "tar --zstd -xf '" + tar.string() + "' -C '" + staging.string() + "'";
  if (std::system(cmd.c_str()) != 0 || !unpacked(staging / set)) {
    fs::remove_all(staging);
    return std::nullopt;
  }
  std::error_code ec;
  fs::rename(staging / set, dir, ec);  // fails harmlessly when another process won the race
  fs::remove_all(staging);
  if (!unpacked(dir)) return std::nullopt;
  return dir;
}

std::optional<std::filesystem::path> lpsb_dir() {
  namespace fs = std::filesystem;
  if (const char* e = std::getenv("INSPIRE_LPSB_DIR"); e && *e && fs::is_directory(e)) return fs::path(e);
  return shared_data_dir("lpsb", "lpsb-dev.tar.zst");
}

std::vector<std::filesystem::path> class_folders(const std::filesystem::path& library) {
  std::vector<std::filesystem::path> classes;
  for (const auto& e : std::filesystem::directory_iterator(library))
    if (e.is_directory()) classes.push_back(e.path());
  std::sort(classes.begin(), classes.end());
  return classes;
}

std::vector<std::filesystem::path> off_models(const std::filesystem::path& class_folder) {
  std::vector<std::filesystem::path> meshes;
  if (!std::filesystem::is_directory(class_folder)) return meshes;
  for (const auto& e : std::filesystem::directory_iterator(class_folder))
    if (e.path().extension() == ".off") meshes.push_back(e.path());
  std::sort(meshes.begin(), meshes.end());
  return meshes;
}

std::optional<std::filesystem::path> lpsb_subset(int per_class) {
  namespace fs = std::filesystem;
  const auto dir = lpsb_dir();
  if (!dir) return std::nullopt;
  const fs::path out = fs::path(INSPIRE_BINARY_DIR) / "data" / ("lpsb_subset_" + std::to_string(per_class) + "_" +
                                                                std::to_string(::getpid()));
  fs::remove_all(out);
  for (const fs::path& c : class_folders(*dir)) {
    const std::vector<fs::path> meshes = off_models(c);
    fs::create_directories(out / c.filename());
    for (int k = 0; k < per_class && k < static_cast<int>(meshes.size()); ++k) {
      const fs::path& m = meshes[static_cast<std::size_t>(k)];
      const std::string stem = m.stem().string();
      fs::create_symlink(m, out / c.filename() / m.filename());
      for (const std::string& extra : {stem + "_labels.txt", stem + "_seg"})
        if (fs::exists(c / extra)) fs::create_symlink(c / extra, out / c.filename() / extra);
    }
  }
  return out;
}

}  // namespace inspire::test
