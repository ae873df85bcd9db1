#include "eval/labeled_model.h"

#include <fstream>
#include <sstream>

#include "core/error.h"
#include "library/indexer.h"

namespace inspire {

std::filesystem::path labels_path_for(const std::filesystem::path& mesh) {
  return mesh.parent_path() / (mesh.stem().string() + "_labels.txt");
}

std::vector<std::filesystem::path> labeled_mesh_files(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> out;
  for (const std::filesystem::path& f : collect_mesh_files({dir}))
    if (std::filesystem::exists(labels_path_for(f))) out.push_back(f);
  return out;
}

FaceLabels read_face_labels(const std::filesystem::path& file, int faces) {
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open labels file");
  FaceLabels r;
  r.face_label.assign(static_cast<std::size_t>(faces), -1);
  std::string name, line;
  while (std::getline(in, name)) {
    while (!name.empty() && (name.back() == '\r' || name.back() == ' ')) name.pop_back();
    if (name.empty()) continue;
    if (!std::getline(in, line)) throw InputError(file.string() + ": label '" + name + "' has no face list");
    int id = -1;
    for (int k = 0; k < static_cast<int>(r.names.size()); ++k)
      if (r.names[static_cast<std::size_t>(k)] == name) id = k;
    if (id < 0) {
      id = static_cast<int>(r.names.size());
      r.names.push_back(name);
    }
    std::istringstream s(line);
    long long f;
    while (s >> f) {
      if (f < 1 || f > faces) throw InputError(file.string() + ": face " + std::to_string(f) + " out of range");
      r.face_label[static_cast<std::size_t>(f - 1)] = id;
    }
  }
  for (int l : r.face_label)
    if (l < 0) throw InputError(file.string() + ": some faces have no label");
  return r;
}

}  // namespace inspire
