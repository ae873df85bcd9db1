// Shared by the assembly tests and bench/assembly_bench.cpp (header-only: it needs only the io
// and sampling libraries and the tests' helpers): an LPSB model cut in two by its part labels (the query is every face
// but one label's, the part is that label's faces). eval/labeled_model (read_face_labels) is not
// linked into the assembly tests, so the labels file is read here, the one copy of it.
#pragma once

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "io/export_mesh.h"
#include "io/load_mesh.h"
#include "sampling/sample_surface.h"
#include "test_util.h"

namespace inspire::test {

struct LpsbCut {
  std::string name;
  Mesh model, query, part;
  std::vector<int> part_faces;
  float diag = 0;
};

// <stem>_labels.txt: a label line, then a line of 1-based faces.
inline std::vector<int> read_lpsb_labels(const std::filesystem::path& off, int faces, int& count) {
  std::ifstream in(off.parent_path() / (off.stem().string() + "_labels.txt"));
  std::vector<int> label(static_cast<std::size_t>(faces), -1);
  std::string name, line;
  count = 0;
  while (std::getline(in, name) && std::getline(in, line)) {
    if (name.empty()) continue;
    std::istringstream s(line);
    int f;
    while (s >> f)
      if (f >= 1 && f <= faces) label[static_cast<std::size_t>(f - 1)] = count;
    ++count;
  }
  return label;
}

// The first model (by file name) of `cls`, cut at the label whose area share is closest to
// `share` (between 3% and 50%).
inline std::optional<LpsbCut> lpsb_cut(const std::filesystem::path& dir, const std::string& cls, double share = 0.2) {
  const std::vector<std::filesystem::path> offs = off_models(dir / cls);
  if (offs.empty()) return std::nullopt;
  LpsbCut c;
  c.name = cls + "/" + offs.front().filename().string();
  c.model = load_mesh(offs.front()).mesh;
  int n = 0;
  const std::vector<int> label = read_lpsb_labels(offs.front(), c.model.num_faces(), n);
  const std::vector<float> area = face_areas(c.model);
  std::vector<double> per(static_cast<std::size_t>(n) + 1, 0);
  double total = 0;
  for (int f = 0; f < c.model.num_faces(); ++f) {
    per[static_cast<std::size_t>(label[static_cast<std::size_t>(f)] + 1)] += area[static_cast<std::size_t>(f)];
    total += area[static_cast<std::size_t>(f)];
  }
  int best = -1;
  for (std::size_t l = 1; l < per.size(); ++l) {
    const double s = per[l] / total;
    if (s < 0.03 || s > 0.5) continue;
    if (best < 0 || std::abs(s - share) < std::abs(per[static_cast<std::size_t>(best)] / total - share))
      best = static_cast<int>(l);
  }
  if (best < 0) return std::nullopt;
  std::vector<int> rest;
  for (int f = 0; f < c.model.num_faces(); ++f)
    (label[static_cast<std::size_t>(f)] + 1 == best ? c.part_faces : rest).push_back(f);
  c.query = extract_faces(c.model, rest);
  c.part = extract_faces(c.model, c.part_faces);
  c.diag = (c.model.V.colwise().maxCoeff() - c.model.V.colwise().minCoeff()).norm();
  return c;
}

}  // namespace inspire::test
