// Writers for the labeled-library file layout (the Labeled PSB layout of ../shared/data):
// <id>.off, <id>_labels.txt and <id>_seg/<k>.seg.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace inspire::synth {

// OFF text of a triangle mesh: "OFF", then "V F E" (E = number of distinct undirected edges),
// V lines of "x y z" with 6 decimals, F lines of "3 a b c" (0-based). Locale-independent and
// byte-for-byte deterministic for a given mesh.
std::string off_text(const Mesh& mesh);

// Writes off_text(mesh) to `path` (overwriting). Throws InputError naming the path when the
// file cannot be written.
void write_off(const std::filesystem::path& path, const Mesh& mesh);

// Label file text: for each distinct label in order of first appearance, a line with the label
// name and a line with the 1-based indices of its faces in increasing order, each followed by
// a space (as the LPSB files are). face_labels has one entry per face; names must be non-empty
// and contain no whitespace (InputError otherwise).
std::string labels_text(const std::vector<std::string>& face_labels);

// Writes labels_text(face_labels) to `path`. Throws InputError on an unwritable path.
void write_face_labels(const std::filesystem::path& path, const std::vector<std::string>& face_labels);

// Writes a benchmark segmentation file: one line per face holding its 0-based segment number.
void write_segmentation(const std::filesystem::path& path, const std::vector<int>& face_segment);

}  // namespace inspire::synth
