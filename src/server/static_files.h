// Static files of the web UI: maps a request path to a file inside the served folder, and
// nothing outside it. Rejected: "..", ".", empty or hidden segments, backslashes, NUL and
// control bytes, absolute or drive paths, and anything whose canonical form leaves the root
// (symbolic links included). Callers pass the already %-decoded path (cpp-httplib decodes
// req.path), so %2e%2e arrives here as "..", and a second decoding pass is refused too.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

namespace inspire {

// The file that `url_path` (e.g. "/assets/index-3f2.js"; "/" means index.html) names inside
// `root`, or nullopt when the path is not allowed or the file does not exist. `root` must be
// an existing folder.
std::optional<std::filesystem::path> resolve_static_path(const std::filesystem::path& root, const std::string& url_path);

// Content type for a file name by extension (text/html, application/javascript, ...).
std::string mime_type_for(const std::filesystem::path& file);

}  // namespace inspire
