// Text from files and users made safe to show: hostile files put bytes in messages (a quoted
// token, a file name, an importer's error) that could drive a terminal (escape sequences),
// break a one-line message or make JSON output invalid.
#pragma once

#include <algorithm>
#include <cstddef>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace inspire {

// `s` with control bytes (including newlines and ESC) and bytes that are not valid UTF-8
// replaced by '?', valid UTF-8 kept (non-English file names stay readable); at most
// `max_bytes` of it, then "...".
std::string printable(std::string_view s, std::size_t max_bytes = 4096);

// `s` as a message quotes a piece of a file: printable, at most `max_bytes`, in single quotes.
std::string quoted_piece(std::string_view s, std::size_t max_bytes = 40);

// `s` with A-Z made a-z and every other byte kept (extensions, header names, host names).
inline std::string ascii_lower(std::string s) {
  for (char& c : s)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return s;
}

// JSON text of `j` (indent as nlohmann's dump); strings that are not valid UTF-8 get U+FFFD
// for their bad bytes instead of an exception.
inline std::string json_text(const nlohmann::json& j, int indent = -1) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace inspire
