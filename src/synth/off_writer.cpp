#include "synth/off_writer.h"

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <fstream>
#include <unordered_map>

#include "core/error.h"

namespace inspire::synth {
namespace {

void put_int(std::string& out, long long v) {
  char buf[24];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

void put_float(std::string& out, float v) {
  char buf[64];
  // Adding +0 turns -0 into 0 so an exact zero never prints as "-0.000000".
  auto r = std::to_chars(buf, buf + sizeof buf, static_cast<double>(v) + 0.0, std::chars_format::fixed, 6);
  out.append(buf, r.ptr);
}

void write_text(const std::filesystem::path& path, const std::string& text, const char* what) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw InputError(std::string(what) + ": cannot open " + path.string() + " for writing");
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  if (!out) throw InputError(std::string(what) + ": failed writing " + path.string());
}

}  // namespace

std::string off_text(const Mesh& mesh) {
  std::vector<std::uint64_t> edges;
  edges.reserve(static_cast<size_t>(mesh.F.rows()) * 3);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::uint32_t>(mesh.F(f, k)), b = static_cast<std::uint32_t>(mesh.F(f, (k + 1) % 3));
      edges.push_back((static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b));
    }
  std::sort(edges.begin(), edges.end());
  const auto num_edges = std::unique(edges.begin(), edges.end()) - edges.begin();

  std::string out;
  out.reserve(static_cast<size_t>(mesh.V.rows()) * 32 + static_cast<size_t>(mesh.F.rows()) * 20 + 64);
  out += "OFF\n";
  put_int(out, mesh.V.rows());
  out += ' ';
  put_int(out, mesh.F.rows());
  out += ' ';
  put_int(out, num_edges);
  out += '\n';
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    put_float(out, mesh.V(i, 0));
    out += ' ';
    put_float(out, mesh.V(i, 1));
    out += ' ';
    put_float(out, mesh.V(i, 2));
    out += '\n';
  }
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    out += "3 ";
    put_int(out, mesh.F(f, 0));
    out += ' ';
    put_int(out, mesh.F(f, 1));
    out += ' ';
    put_int(out, mesh.F(f, 2));
    out += '\n';
  }
  return out;
}

void write_off(const std::filesystem::path& path, const Mesh& mesh) { write_text(path, off_text(mesh), "write_off"); }

std::string labels_text(const std::vector<std::string>& face_labels) {
  std::vector<std::string> order;
  std::unordered_map<std::string, std::vector<int>> faces;
  for (size_t f = 0; f < face_labels.size(); ++f) {
    const std::string& name = face_labels[f];
    if (name.empty() || name.find_first_of(" \t\r\n") != std::string::npos)
      throw InputError("labels_text: face " + std::to_string(f) + " has an empty label or one with whitespace: '" +
                       name + "'");
    auto [it, inserted] = faces.try_emplace(name);
    if (inserted) order.push_back(name);
    it->second.push_back(static_cast<int>(f) + 1);
  }
  std::string out;
  for (const auto& name : order) {
    out += name;
    out += '\n';
    for (int f : faces[name]) {
      put_int(out, f);
      out += ' ';
    }
    out += '\n';
  }
  return out;
}

void write_face_labels(const std::filesystem::path& path, const std::vector<std::string>& face_labels) {
  write_text(path, labels_text(face_labels), "write_face_labels");
}

void write_segmentation(const std::filesystem::path& path, const std::vector<int>& face_segment) {
  std::string out;
  out.reserve(face_segment.size() * 3);
  for (int s : face_segment) {
    put_int(out, s);
    out += '\n';
  }
  write_text(path, out, "write_segmentation");
}

}  // namespace inspire::synth
