#include "io/ply_reader.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <type_traits>
#include <unordered_set>
#include <vector>

#include "core/error.h"
#include "core/printable.h"
#include "io/polygon_soup.h"

namespace inspire {
namespace {

enum class Format { kAscii, kBinaryLittleEndian, kBinaryBigEndian };
enum class Scalar : std::uint8_t { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };
enum class Role : std::uint8_t { kSkip, kX, kY, kZ, kIndices };

struct Property {
  std::string name;
  Scalar type = Scalar::kF32;  // the item type of a list
  bool list = false;
  Scalar count_type = Scalar::kU8;
  Role role = Role::kSkip;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> props;
};

struct Header {
  Format format = Format::kAscii;
  std::vector<Element> elements;
  std::size_t data_begin = 0;  // offset of the first data byte
};

[[noreturn]] void fail(const std::string& what) { throw InputError("PLY " + what); }


std::size_t size_of(Scalar t) {
  switch (t) {
    case Scalar::kI8:
    case Scalar::kU8: return 1;
    case Scalar::kI16:
    case Scalar::kU16: return 2;
    case Scalar::kI32:
    case Scalar::kU32:
    case Scalar::kF32: return 4;
    case Scalar::kF64: return 8;
  }
  return 1;
}

bool is_integer(Scalar t) { return t != Scalar::kF32 && t != Scalar::kF64; }

std::optional<Scalar> scalar_named(std::string_view n) {
  if (n == "char" || n == "int8") return Scalar::kI8;
  if (n == "uchar" || n == "uint8") return Scalar::kU8;
  if (n == "short" || n == "int16") return Scalar::kI16;
  if (n == "ushort" || n == "uint16") return Scalar::kU16;
  if (n == "int" || n == "int32") return Scalar::kI32;
  if (n == "uint" || n == "uint32") return Scalar::kU32;
  if (n == "float" || n == "float32") return Scalar::kF32;
  if (n == "double" || n == "float64") return Scalar::kF64;
  return std::nullopt;
}

bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_blank(line[i])) ++i;
    const std::size_t b = i;
    while (i < line.size() && !is_blank(line[i])) ++i;
    if (i > b) out.push_back(line.substr(b, i - b));
  }
  return out;
}

std::optional<std::uint64_t> parse_count(std::string_view s) {
  std::uint64_t v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

Header parse_header(std::string_view bytes) {
  Header h;
  std::size_t pos = 0;
  int line_no = 0;
  bool have_format = false;
  bool ended = false;
  std::unordered_set<std::string_view> element_names;
  std::unordered_set<std::string_view> property_names;  // of the last element
  while (pos < bytes.size()) {
    std::size_t nl = bytes.find('\n', pos);
    const bool last = nl == std::string_view::npos;
    if (last) nl = bytes.size();
    std::string_view line = bytes.substr(pos, nl - pos);
    pos = last ? nl : nl + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);  // CRLF
    ++line_no;
    const auto tok = split(line);
    if (line_no == 1) {
      if (tok.size() != 1 || tok[0] != "ply") fail("file does not start with the line 'ply'");
      continue;
    }
    if (tok.empty()) continue;
    const std::string_view key = tok[0];
    if (key == "comment" || key == "obj_info") continue;
    if (key == "end_header") {
      if (tok.size() != 1) fail("header line " + quoted_piece(line) + " is not a plain end_header");
      ended = true;
      break;
    }
    if (key == "format") {
      if (tok.size() != 3 || have_format) fail("header has a bad or second format line " + quoted_piece(line));
      if (tok[1] == "ascii") h.format = Format::kAscii;
      else if (tok[1] == "binary_little_endian") h.format = Format::kBinaryLittleEndian;
      else if (tok[1] == "binary_big_endian") h.format = Format::kBinaryBigEndian;
      else fail("format " + quoted_piece(tok[1]) + " is not ascii, binary_little_endian or binary_big_endian");
      have_format = true;
      continue;
    }
    if (key == "element") {
      if (tok.size() != 3) fail("header line " + quoted_piece(line) + " is not 'element <name> <count>'");
      const auto n = parse_count(tok[2]);
      if (!n) fail("element " + quoted_piece(tok[1]) + " has count " + quoted_piece(tok[2]) + ", not a non-negative integer");
      if (!element_names.insert(tok[1]).second) fail("header declares element " + quoted_piece(tok[1]) + " twice");
      property_names.clear();
      h.elements.push_back(Element{std::string(tok[1]), *n, {}});
      continue;
    }
    if (key == "property") {
      if (h.elements.empty()) fail("header has a property before any element");
      Property p;
      if (tok.size() == 5 && tok[1] == "list") {
        const auto ct = scalar_named(tok[2]);
        const auto it = scalar_named(tok[3]);
        if (!ct || !it) fail("property list " + quoted_piece(tok[4]) + " has an unknown type in " + quoted_piece(line));
        if (!is_integer(*ct)) fail("property list " + quoted_piece(tok[4]) + " has a non-integer count type " + quoted_piece(tok[2]));
        p.list = true;
        p.count_type = *ct;
        p.type = *it;
        p.name = std::string(tok[4]);
      } else if (tok.size() == 3 && tok[1] != "list") {
        const auto t = scalar_named(tok[1]);
        if (!t) fail("property " + quoted_piece(tok[2]) + " has an unknown type " + quoted_piece(tok[1]));
        p.type = *t;
        p.name = std::string(tok[2]);
      } else {
        fail("header line " + quoted_piece(line) + " is not 'property <type> <name>' or 'property list <type> <type> <name>'");
      }
      Element& e = h.elements.back();
      if (!property_names.insert(tok.back()).second)
        fail("element " + quoted_piece(e.name) + " declares property " + quoted_piece(p.name) + " twice");
      e.props.push_back(std::move(p));
      continue;
    }
    fail("header line " + quoted_piece(line) + " has an unknown keyword");
  }
  if (!ended) fail("header is truncated (no end_header)");
  if (!have_format) fail("header has no format line");
  h.data_begin = pos;
  return h;
}

// Marks the properties this reader uses; returns the indices of the vertex and face elements.
std::pair<int, int> assign_roles(Header& h) {
  int vertex = -1;
  int face = -1;
  for (std::size_t i = 0; i < h.elements.size(); ++i) {
    Element& e = h.elements[i];
    if (e.name == "vertex") {
      vertex = static_cast<int>(i);
      bool seen[3] = {false, false, false};
      for (Property& p : e.props) {
        const int axis = p.name == "x" ? 0 : p.name == "y" ? 1 : p.name == "z" ? 2 : -1;
        if (axis < 0) continue;
        if (p.list) fail("vertex property " + quoted_piece(p.name) + " is a list");
        p.role = axis == 0 ? Role::kX : axis == 1 ? Role::kY : Role::kZ;
        seen[axis] = true;
      }
      if (!seen[0] || !seen[1] || !seen[2]) fail("vertex element lacks an x, y or z property");
    } else if (e.name == "face") {
      face = static_cast<int>(i);
      for (Property& p : e.props) {
        if (!p.list || (p.name != "vertex_indices" && p.name != "vertex_index")) continue;
        if (!is_integer(p.type)) fail("face list " + quoted_piece(p.name) + " has non-integer items");
        p.role = Role::kIndices;
        break;
      }
      bool found = false;
      for (const Property& p : e.props) found = found || p.role == Role::kIndices;
      if (!found) fail("face element has no vertex_indices list");
    }
  }
  if (vertex < 0) fail("file has no vertex element");
  if (face < 0) {
    for (const Element& e : h.elements)
      if (e.name == "tristrips") fail("file has triangle strips (tristrips), which this reader does not take");
    fail("file has no face element (a point cloud, not a mesh)");
  }
  if (h.elements[static_cast<std::size_t>(vertex)].count > static_cast<std::uint64_t>(std::numeric_limits<int>::max()))
    fail("file declares more vertices than this reader takes");
  return {vertex, face};
}

// Refuses counts the data cannot hold, before anything is allocated: a binary record takes at
// least the sum of its scalar sizes (lists empty), an ascii value at least two characters.
void check_counts_fit(const Header& h, std::size_t data_bytes) {
  std::uint64_t left = data_bytes + (h.format == Format::kAscii ? 1 : 0);  // the last value may end the file
  for (const Element& e : h.elements) {
    std::uint64_t per_record = 0;
    for (const Property& p : e.props)
      per_record += h.format == Format::kAscii ? 2 : size_of(p.list ? p.count_type : p.type);
    if (per_record == 0) continue;  // an element without properties holds no data
    if (e.count > left / per_record)
      fail("header declares " + std::to_string(e.count) + " " + quoted_piece(e.name) + " elements, more than the " +
           std::to_string(data_bytes) + " bytes of data can hold");
    left -= e.count * per_record;
  }
}

template <class U>
U swapped(U u) {
  if constexpr (sizeof(U) == 2) return static_cast<U>(__builtin_bswap16(u));
  else if constexpr (sizeof(U) == 4) return __builtin_bswap32(u);
  else return __builtin_bswap64(u);
}

template <class T>
T load(const unsigned char* p, bool swap) {
  if constexpr (sizeof(T) == 1) {
    return static_cast<T>(*p);
  } else {
    using U = std::conditional_t<sizeof(T) == 2, std::uint16_t, std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>>;
    U u;
    std::memcpy(&u, p, sizeof u);
    if (swap) u = swapped(u);
    return std::bit_cast<T>(u);
  }
}

double load_real(Scalar t, const unsigned char* p, bool swap) {
  switch (t) {
    case Scalar::kI8: return load<std::int8_t>(p, swap);
    case Scalar::kU8: return load<std::uint8_t>(p, swap);
    case Scalar::kI16: return load<std::int16_t>(p, swap);
    case Scalar::kU16: return load<std::uint16_t>(p, swap);
    case Scalar::kI32: return load<std::int32_t>(p, swap);
    case Scalar::kU32: return load<std::uint32_t>(p, swap);
    case Scalar::kF32: return load<float>(p, swap);
    case Scalar::kF64: return load<double>(p, swap);
  }
  return 0;
}

std::int64_t load_int(Scalar t, const unsigned char* p, bool swap) {
  switch (t) {
    case Scalar::kI8: return load<std::int8_t>(p, swap);
    case Scalar::kU8: return load<std::uint8_t>(p, swap);
    case Scalar::kI16: return load<std::int16_t>(p, swap);
    case Scalar::kU16: return load<std::uint16_t>(p, swap);
    case Scalar::kI32: return load<std::int32_t>(p, swap);
    case Scalar::kU32: return load<std::uint32_t>(p, swap);
    default: return 0;  // never: integer types only (checked in the header)
  }
}

void store_coordinate(std::vector<float>& xyz, std::uint64_t vertex, Role role, double value) {
  if (!(std::fabs(value) <= std::numeric_limits<float>::max()))  // NaN, infinite or beyond float
    fail("vertex " + std::to_string(vertex) + " has a NaN or infinite coordinate");
  xyz[3 * vertex + static_cast<std::size_t>(role) - static_cast<std::size_t>(Role::kX)] = static_cast<float>(value);
}

[[noreturn]] void truncated(const Element& e, std::uint64_t record) {
  fail("data is truncated in " + quoted_piece(e.name) + " element " + std::to_string(record) + " of " +
       std::to_string(e.count));
}

void read_binary(const Header& h, std::string_view bytes, int vertex_el, std::vector<float>& xyz, FanTriangulator& faces) {
  const bool file_big = h.format == Format::kBinaryBigEndian;
  const bool swap = file_big != (std::endian::native == std::endian::big);
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data()) + h.data_begin;
  const auto* const end = reinterpret_cast<const unsigned char*>(bytes.data()) + bytes.size();
  for (std::size_t ei = 0; ei < h.elements.size(); ++ei) {
    const Element& e = h.elements[ei];
    if (e.props.empty()) continue;
    const bool is_vertex = static_cast<int>(ei) == vertex_el;
    for (std::uint64_t r = 0; r < e.count; ++r) {
      for (const Property& pr : e.props) {
        if (!pr.list) {
          const std::size_t s = size_of(pr.type);
          if (static_cast<std::size_t>(end - p) < s) truncated(e, r);
          if (is_vertex && pr.role != Role::kSkip) store_coordinate(xyz, r, pr.role, load_real(pr.type, p, swap));
          p += s;
          continue;
        }
        const std::size_t cs = size_of(pr.count_type);
        if (static_cast<std::size_t>(end - p) < cs) truncated(e, r);
        const std::int64_t n = load_int(pr.count_type, p, swap);
        p += cs;
        if (n < 0) fail(quoted_piece(e.name) + " element " + std::to_string(r) + " has a negative list count " + std::to_string(n));
        const std::size_t item = size_of(pr.type);
        if (static_cast<std::uint64_t>(n) > static_cast<std::size_t>(end - p) / item) truncated(e, r);
        if (pr.role == Role::kIndices) {
          faces.begin_face();
          for (std::int64_t k = 0; k < n; ++k) faces.corner(load_int(pr.type, p + static_cast<std::size_t>(k) * item, swap));
          faces.end_face();
        }
        p += static_cast<std::size_t>(n) * item;
      }
    }
  }
  if (p != end)
    fail("data has " + std::to_string(end - p) + " bytes after the last element (the header does not describe the data)");
}

// Ascii data: one record per line, values separated by spaces or tabs; blank lines are ignored.
class AsciiLines {
 public:
  AsciiLines(std::string_view bytes, std::size_t begin) : bytes_(bytes), pos_(begin) {}

  // The next non-blank line, or nullopt at the end of the data.
  std::optional<std::string_view> next() {
    while (pos_ < bytes_.size()) {
      std::size_t nl = bytes_.find('\n', pos_);
      if (nl == std::string_view::npos) nl = bytes_.size();
      const std::string_view line = bytes_.substr(pos_, nl - pos_);
      pos_ = nl + 1;
      for (char c : line)
        if (!is_blank(c)) return line;
    }
    return std::nullopt;
  }

 private:
  std::string_view bytes_;
  std::size_t pos_;
};

std::string_view next_token(std::string_view& rest) {
  std::size_t i = 0;
  while (i < rest.size() && is_blank(rest[i])) ++i;
  std::size_t j = i;
  while (j < rest.size() && !is_blank(rest[j])) ++j;
  const std::string_view tok = rest.substr(i, j - i);
  rest.remove_prefix(j);
  return tok;
}

std::optional<double> to_real(std::string_view t) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  double v = 0;
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || r.ec != std::errc() || r.ptr != t.data() + t.size()) return std::nullopt;
  return v;
}

std::optional<std::int64_t> to_int(std::string_view t) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  std::int64_t v = 0;
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || r.ec != std::errc() || r.ptr != t.data() + t.size()) return std::nullopt;
  return v;
}

void read_ascii(const Header& h, std::string_view bytes, int vertex_el, std::vector<float>& xyz, FanTriangulator& faces) {
  AsciiLines lines(bytes, h.data_begin);
  for (std::size_t ei = 0; ei < h.elements.size(); ++ei) {
    const Element& e = h.elements[ei];
    if (e.props.empty()) continue;
    const bool is_vertex = static_cast<int>(ei) == vertex_el;
    for (std::uint64_t r = 0; r < e.count; ++r) {
      const auto line = lines.next();
      if (!line) truncated(e, r);
      std::string_view rest = *line;
      const auto where = [&] { return quoted_piece(e.name) + " element " + std::to_string(r); };
      const auto value = [&]() {
        const std::string_view t = next_token(rest);
        if (t.empty()) fail(where() + " has fewer values on its line than the header declares");
        return t;
      };
      for (const Property& pr : e.props) {
        if (!pr.list) {
          const std::string_view t = value();
          const auto v = to_real(t);
          if (!v) fail(where() + " has " + quoted_piece(t) + " where a number belongs");
          if (is_vertex && pr.role != Role::kSkip) store_coordinate(xyz, r, pr.role, *v);
          continue;
        }
        const std::string_view ct = value();
        const auto n = to_int(ct);
        if (!n || *n < 0) fail(where() + " has list count " + quoted_piece(ct) + ", not a non-negative integer");
        if (pr.role == Role::kIndices) faces.begin_face();
        for (std::int64_t k = 0; k < *n; ++k) {
          const std::string_view t = value();
          if (pr.role == Role::kIndices) {
            const auto v = to_int(t);
            if (!v) fail(where() + " has vertex index " + quoted_piece(t) + ", not an integer");
            faces.corner(*v);
          } else if (!to_real(t)) {
            fail(where() + " has " + quoted_piece(t) + " where a number belongs");
          }
        }
        if (pr.role == Role::kIndices) faces.end_face();
      }
      if (!next_token(rest).empty()) fail(where() + " has more values on its line than the header declares");
    }
  }
  if (const auto extra = lines.next()) fail("data goes on after the last element: " + quoted_piece(*extra));
}

}  // namespace

TriangleMesh parse_ply(std::string_view bytes, const SoupReadOptions& options) {
  Header h = parse_header(bytes);
  const auto [vertex_el, face_el] = assign_roles(h);
  check_counts_fit(h, bytes.size() - h.data_begin);

  const Element& ve = h.elements[static_cast<std::size_t>(vertex_el)];
  const Element& fe = h.elements[static_cast<std::size_t>(face_el)];
  std::vector<float> xyz(static_cast<std::size_t>(ve.count) * 3, 0.0f);
  FanTriangulator faces("PLY", static_cast<std::int64_t>(ve.count), options.max_faces);
  {
    // Reserve for as many triangles as the data could hold as triangle records.
    std::size_t tri_record = 0;
    for (const Property& p : fe.props)
      tri_record += h.format == Format::kAscii ? (p.role == Role::kIndices ? 8 : 2)
                                               : size_of(p.list ? p.count_type : p.type) + (p.role == Role::kIndices ? 3 * size_of(p.type) : 0);
    const std::uint64_t fit = (bytes.size() - h.data_begin) / std::max<std::size_t>(tri_record, 1);
    faces.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(fe.count, fit)));
  }
  if (h.format == Format::kAscii) read_ascii(h, bytes, vertex_el, xyz, faces);
  else read_binary(h, bytes, vertex_el, xyz, faces);
  return build_triangle_mesh(xyz, faces, options.weld);
}

}  // namespace inspire
