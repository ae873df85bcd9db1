#include "server/static_files.h"

#include "core/printable.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <system_error>

namespace inspire {
namespace fs = std::filesystem;

std::optional<fs::path> resolve_static_path(const fs::path& root, const std::string& url_path) {
  if (url_path.empty() || url_path.front() != '/' || url_path.size() > 1024) return std::nullopt;
  std::string rel = url_path.substr(1);
  if (rel.empty() || rel.back() == '/') rel += "index.html";
  // Byte-level checks: no control bytes, no backslashes, no leftover %-encoding (double encoding).
  for (unsigned char c : rel)
    if (c < 0x20 || c == 0x7f || c == '\\' || c == '%' || c == ':') return std::nullopt;
  // Segment checks: no "..", ".", empty (//) or hidden segments.
  std::size_t start = 0;
  while (start <= rel.size()) {
    const std::size_t end = std::min(rel.find('/', start), rel.size());
    const std::string seg = rel.substr(start, end - start);
    if (seg.empty() || seg.front() == '.') return std::nullopt;
    start = end + 1;
  }
  std::error_code ec;
  const fs::path base = fs::canonical(root, ec);
  if (ec) return std::nullopt;
  const fs::path file = fs::canonical(base / fs::path(rel), ec);
  if (ec) return std::nullopt;
  // The canonical file must lie strictly below the canonical root (catches symbolic links).
  auto [b, f] = std::mismatch(base.begin(), base.end(), file.begin(), file.end());
  if (b != base.end() || f == file.end()) return std::nullopt;
  if (!fs::is_regular_file(file, ec)) return std::nullopt;
  return file;
}

std::string mime_type_for(const fs::path& file) {
  static const std::map<std::string, std::string> types = {
      {".html", "text/html; charset=utf-8"}, {".js", "application/javascript"}, {".mjs", "application/javascript"},
      {".css", "text/css"},                   {".json", "application/json"},     {".svg", "image/svg+xml"},
      {".png", "image/png"},                  {".jpg", "image/jpeg"},            {".ico", "image/x-icon"},
      {".wasm", "application/wasm"},          {".glb", "model/gltf-binary"},     {".txt", "text/plain; charset=utf-8"},
      {".map", "application/json"}};
  const std::string ext = ascii_lower(file.extension().string());
  auto it = types.find(ext);
  return it == types.end() ? "application/octet-stream" : it->second;
}

}  // namespace inspire
