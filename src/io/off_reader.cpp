#include "io/off_reader.h"

#include <assimp/fast_atof.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <utility>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/printable.h"

namespace inspire {
namespace {

[[noreturn]] void fail(const std::string& what) { throw InputError("OFF " + what); }


bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// The lines of the text with comments taken off; blank ones are passed over.
class Lines {
 public:
  explicit Lines(std::string_view s) : s_(s) {}

  std::optional<std::string_view> next() {
    while (pos_ < s_.size()) {
      std::size_t nl = s_.find('\n', pos_);
      if (nl == std::string_view::npos) nl = s_.size();
      std::string_view line = s_.substr(pos_, nl - pos_);
      pos_ = nl + 1;
      if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
      for (char c : line)
        if (!is_blank(c)) return line;
    }
    return std::nullopt;
  }
  std::size_t pos() const { return pos_ < s_.size() ? pos_ : s_.size(); }

 private:
  std::string_view s_;
  std::size_t pos_ = 0;
};

std::string_view next_token(std::string_view& rest) {
  std::size_t i = 0;
  while (i < rest.size() && is_blank(rest[i])) ++i;
  std::size_t j = i;
  while (j < rest.size() && !is_blank(rest[j])) ++j;
  const std::string_view t = rest.substr(i, j - i);
  rest.remove_prefix(j);
  return t;
}

template <class T>
std::optional<T> to_number(std::string_view t) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  T v{};
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || r.ec != std::errc() || r.ptr != t.data() + t.size()) return std::nullopt;
  return v;
}

// A coordinate as Assimp's OFF reader converted it (its fast_atof, at times a unit in the last
// place off the nearest float), so that OFF files read bit for bit as they did through Assimp;
// where its conversion is wrong beyond that (it overflows on long digit strings), the correctly
// rounded value. The syntax is from_chars's.
struct FastAtofError : std::exception {
  template <class... Parts>
  explicit FastAtofError(Parts&&...) {}
};

std::optional<float> to_coordinate(std::string_view t) {
  const auto exact = to_number<double>(t);
  if (!exact) return std::nullopt;
  char buf[128];
  if (t.size() >= sizeof buf) return static_cast<float>(*exact);
  std::memcpy(buf, t.data(), t.size());
  buf[t.size()] = '\0';
  float fast = 0;
  try {
    if (Assimp::fast_atoreal_move<float, FastAtofError>(buf, fast) != buf + t.size()) return static_cast<float>(*exact);
  } catch (const FastAtofError&) {
    return static_cast<float>(*exact);
  }
  if (!(std::fabs(fast - *exact) <= 1e-6 * std::fabs(*exact))) return static_cast<float>(*exact);
  return fast;
}

struct Keyword {
  bool ok = false;
  bool homogeneous = false;
  bool dimension = false;
};

Keyword keyword(std::string_view w) {
  Keyword k;
  std::size_t i = 0;
  if (w.substr(i, 2) == "ST") i += 2;
  if (w.substr(i, 1) == "C") i += 1;
  if (w.substr(i, 1) == "N") i += 1;
  if (w.substr(i, 1) == "4") i += 1, k.homogeneous = true;
  if (w.substr(i, 1) == "n") i += 1, k.dimension = true;
  if (w.substr(i) != "OFF") return Keyword{};
  k.ok = true;
  return k;
}

// Reads header words across lines; `rest` is what is left of the current line.
struct HeaderWords {
  Lines& lines;
  std::string_view rest;
  std::string_view next() {
    for (;;) {
      const std::string_view t = next_token(rest);
      if (!t.empty()) return t;
      const auto line = lines.next();
      if (!line) fail("header is truncated");
      rest = *line;
    }
  }
};

}  // namespace

bool starts_like_off(std::string_view head) {
  Lines lines(head);
  const auto line = lines.next();
  if (!line) return false;
  std::string_view rest = *line;
  return keyword(next_token(rest)).ok;
}

TriangleMesh parse_off(std::string_view bytes, const SoupReadOptions& options) {
  Lines lines(bytes);
  HeaderWords words{lines, {}};
  std::string_view w = words.next();
  const Keyword key = keyword(w);
  std::uint64_t dims = 3;
  if (key.ok) {
    w = words.next();
    if (w == "BINARY") fail("in binary form is not supported (write it as text OFF)");
    if (key.dimension) {
      const auto d = to_number<std::uint64_t>(w);
      if (!d || *d < 1 || *d > 3) fail("header has dimension " + quoted_piece(w) + "; 1 to 3 are supported");
      dims = *d;
      w = words.next();
    }
  } else if (!to_number<std::uint64_t>(w)) {
    fail("file does not start with an OFF keyword or counts (its first word is " + quoted_piece(w) + ")");
  }
  const std::string_view wv = w;
  const std::string_view wf = words.next();
  const std::string_view we = words.next();
  const auto nv = to_number<std::uint64_t>(wv);
  const auto nf = to_number<std::uint64_t>(wf);
  if (!nv || !nf || !to_number<std::uint64_t>(we))
    fail("header counts " + quoted_piece(wv) + " " + quoted_piece(wf) + " " + quoted_piece(we) +
         " are not three non-negative integers (vertices faces edges)");
  if (!next_token(words.rest).empty()) fail("header has more than three counts on its line");

  // Each value takes at least a character and a separator, a face at least its corner count.
  const std::uint64_t values_per_vertex = dims + (key.homogeneous ? 1 : 0);
  const std::uint64_t left = bytes.size() - lines.pos() + 1;  // the last value may end the file
  if (*nv > static_cast<std::uint64_t>(std::numeric_limits<int>::max()) || *nv > left / (2 * values_per_vertex) ||
      *nf > (left - *nv * 2 * values_per_vertex) / 2)
    fail("header declares " + std::to_string(*nv) + " vertices and " + std::to_string(*nf) + " faces, more than the " +
         std::to_string(bytes.size() - lines.pos()) + " bytes after it can hold");

  std::vector<float> xyz(static_cast<std::size_t>(*nv) * 3, 0.0f);
  for (std::uint64_t v = 0; v < *nv; ++v) {
    const auto line = lines.next();
    if (!line) fail("data is truncated at vertex " + std::to_string(v) + " of " + std::to_string(*nv));
    std::string_view rest = *line;
    float c[4] = {0, 0, 0, 1};
    for (std::uint64_t k = 0; k < values_per_vertex; ++k) {
      const std::string_view t = next_token(rest);
      if (t.empty()) fail("vertex " + std::to_string(v) + " has fewer than " + std::to_string(values_per_vertex) + " values");
      const auto x = to_coordinate(t);
      if (!x) fail("vertex " + std::to_string(v) + " has " + quoted_piece(t) + " where a number belongs");
      c[k < dims ? k : 3] = *x;
    }
    for (std::uint64_t k = 0; k < 3; ++k) {
      const float x = key.homogeneous ? c[k] / c[3] : c[k];
      if (!std::isfinite(x)) fail("vertex " + std::to_string(v) + " has a NaN or infinite coordinate");
      xyz[3 * v + k] = x;
    }
  }
  FanTriangulator faces("OFF", static_cast<std::int64_t>(*nv), options.max_faces);
  faces.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(*nf, (bytes.size() - lines.pos()) / 8)));
  for (std::uint64_t f = 0; f < *nf; ++f) {
    const auto line = lines.next();
    if (!line) fail("data is truncated at face " + std::to_string(f) + " of " + std::to_string(*nf));
    std::string_view rest = *line;
    const std::string_view kt = next_token(rest);
    const auto k = to_number<std::int64_t>(kt);
    if (!k || *k < 0) fail("face " + std::to_string(f) + " has corner count " + quoted_piece(kt) + ", not a non-negative integer");
    faces.begin_face();
    for (std::int64_t i = 0; i < *k; ++i) {
      const std::string_view t = next_token(rest);
      if (t.empty()) fail("face " + std::to_string(f) + " lists fewer than its " + std::to_string(*k) + " corners");
      const auto idx = to_number<std::int64_t>(t);
      if (!idx) fail("face " + std::to_string(f) + " has vertex index " + quoted_piece(t) + ", not an integer");
      faces.corner(*idx);
    }
    faces.end_face();  // anything after the indices (a colour) is not ours to read
  }
  if (const auto extra = lines.next()) fail("data goes on after the last face: " + quoted_piece(*extra));
  return build_triangle_mesh(xyz, faces, options.weld);
}

}  // namespace inspire
