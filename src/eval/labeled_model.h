// Reading the labeled-library layout of ../shared/data (LPSB): <Class>/<id>.off with
// <id>_labels.txt (pairs of lines: a label, then the 1-based faces carrying it) and
// <id>_seg/*.seg (one segment number per face, per human segmentation).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace inspire {

// Face labels of a model: label index per face, and the label names. Throws InputError for a
// missing or malformed file, a face index outside [1, faces], or faces left unlabeled.
struct FaceLabels {
  std::vector<std::string> names;  // distinct labels in file order
  std::vector<int> face_label;     // F entries: index into names
};
FaceLabels read_face_labels(const std::filesystem::path& labels_file, int faces);

// The labels file beside a mesh: <stem>_labels.txt.
std::filesystem::path labels_path_for(const std::filesystem::path& mesh);

// The mesh files under `dir` (recursively, in collect_mesh_files order) that have a labels file.
std::vector<std::filesystem::path> labeled_mesh_files(const std::filesystem::path& dir);

}  // namespace inspire
