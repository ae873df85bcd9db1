#include "io/collada_checks.h"

#include <pugixml.hpp>

#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/error.h"
#include "core/printable.h"

namespace inspire {
namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

// A whole number of at most 15 digits, surrounded by nothing but white space.
std::optional<std::uint64_t> whole(std::string_view s) {
  std::size_t b = 0, e = s.size();
  while (b < e && is_space(s[b])) ++b;
  while (e > b && is_space(s[e - 1])) --e;
  if (b == e || e - b > 15) return std::nullopt;
  std::uint64_t v = 0;
  for (std::size_t i = b; i < e; ++i) {
    if (s[i] < '0' || s[i] > '9') return std::nullopt;
    v = v * 10 + static_cast<std::uint64_t>(s[i] - '0');
  }
  return v;
}

// Calls f(token) for each white-space separated token of s; stops when f returns false.
template <class F>
void for_each_token(std::string_view s, F&& f) {
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && is_space(s[i])) ++i;
    std::size_t j = i;
    while (j < s.size() && !is_space(s[j])) ++j;
    if (j > i && !f(s.substr(i, j - i))) return;
    i = j;
  }
}

std::string name_of(const pugi::xml_node& n) {
  std::string s = std::string("<") + n.name() + ">";
  if (const char* id = n.attribute("id").value(); *id) s += " '" + printable(id, 60) + "'";
  return s;
}

// The document's ids and what they hold, gathered in one walk.
struct Tables {
  std::unordered_map<std::string, std::uint64_t> array_count;   // *_array id -> declared count
  std::unordered_map<std::string, std::uint64_t> source_count;  // <source> id -> accessor count
  std::unordered_map<std::string, std::uint64_t> vertices_count;  // <vertices> id -> POSITION count
  std::vector<pugi::xml_node> accessors, vertices, primitives;
};

bool ends_with(std::string_view s, std::string_view tail) {
  return s.size() >= tail.size() && s.substr(s.size() - tail.size()) == tail;
}

bool is_primitive(std::string_view n) {
  return n == "triangles" || n == "polylist" || n == "polygons" || n == "lines" || n == "linestrips" ||
         n == "trifans" || n == "tristrips";
}

// The numeric attributes Assimp reads as counts and offsets must be whole numbers no larger
// than the file: no array of that many values fits in it.
void check_numeric_attributes(const pugi::xml_node& n, std::uint64_t limit) {
  for (const char* key : {"count", "stride", "offset", "set"}) {
    const pugi::xml_attribute a = n.attribute(key);
    if (!a) continue;
    const auto v = whole(a.value());
    if (!v) throw InputError("Collada " + name_of(n) + " has " + key + "='" + printable(a.value(), 40) + "', not a whole number");
    if (*v > limit)
      throw InputError("Collada " + name_of(n) + " declares " + key + " " + std::to_string(*v) + ", more than a file of " +
                       std::to_string(limit) + " bytes holds");
  }
}

void check_array(const pugi::xml_node& n, Tables& t) {
  if (!n.attribute("count")) throw InputError("Collada " + name_of(n) + " has no count");
  const std::uint64_t count = *whole(n.attribute("count").value());
  std::uint64_t tokens = 0;
  for_each_token(n.child_value(), [&](std::string_view) { return ++tokens < count; });
  if (tokens < count)
    throw InputError("Collada " + name_of(n) + " declares " + std::to_string(count) + " values but holds " + std::to_string(tokens));
  if (const char* id = n.attribute("id").value(); *id) t.array_count[id] = count;
}

void gather(const pugi::xml_node& root, std::uint64_t limit, Tables& t) {
  std::vector<pugi::xml_node> stack{root};
  while (!stack.empty()) {
    const pugi::xml_node n = stack.back();
    stack.pop_back();
    for (pugi::xml_node c = n.last_child(); c; c = c.previous_sibling())
      if (c.type() == pugi::node_element) stack.push_back(c);
    if (n.type() != pugi::node_element) continue;
    check_numeric_attributes(n, limit);
    const std::string_view name = n.name();
    if (ends_with(name, "_array")) check_array(n, t);
    else if (name == "accessor") t.accessors.push_back(n);
    else if (name == "vertices") t.vertices.push_back(n);
    else if (is_primitive(name)) t.primitives.push_back(n);
  }
}

std::string target(const pugi::xml_node& n, const char* attr) {
  const char* v = n.attribute(attr).value();
  return v[0] == '#' ? std::string(v + 1) : std::string();
}

std::uint64_t attr_or(const pugi::xml_node& n, const char* key, std::uint64_t otherwise) {
  const pugi::xml_attribute a = n.attribute(key);
  return a ? *whole(a.value()) : otherwise;
}

void check_accessors(Tables& t) {
  for (const pugi::xml_node& a : t.accessors) {
    const std::uint64_t count = attr_or(a, "count", 0), stride = attr_or(a, "stride", 1), offset = attr_or(a, "offset", 0);
    if (stride == 0) throw InputError("Collada " + name_of(a) + " has stride 0");
    std::uint64_t params = 0;
    for (pugi::xml_node p = a.child("param"); p; p = p.next_sibling("param")) ++params;
    const auto arr = t.array_count.find(target(a, "source"));
    if (arr != t.array_count.end() && count > 0) {
      const std::uint64_t needed = offset + (count - 1) * stride + std::max<std::uint64_t>(params, 1);
      if (needed > arr->second)
        throw InputError("Collada <accessor> of '" + printable(arr->first, 60) + "' reads " + std::to_string(needed) +
                         " values of an array of " + std::to_string(arr->second));
    }
    for (pugi::xml_node s = a.parent(); s; s = s.parent())
      if (std::strcmp(s.name(), "source") == 0) {
        if (const char* id = s.attribute("id").value(); *id) t.source_count[id] = count;
        break;
      }
  }
  for (const pugi::xml_node& v : t.vertices)
    for (pugi::xml_node in = v.child("input"); in; in = in.next_sibling("input"))
      if (std::strcmp(in.attribute("semantic").value(), "POSITION") == 0) {
        const auto s = t.source_count.find(target(in, "source"));
        if (s != t.source_count.end() && *v.attribute("id").value()) t.vertices_count[v.attribute("id").value()] = s->second;
      }
}

// Every index of a primitive's <p> lists must fall inside the source its input offset reads.
void check_primitive(const pugi::xml_node& prim, const Tables& t, std::uint64_t limit) {
  std::vector<std::uint64_t> bound;  // per input offset: the smallest source size read there
  for (pugi::xml_node in = prim.child("input"); in; in = in.next_sibling("input")) {
    const std::uint64_t off = attr_or(in, "offset", 0);
    if (off >= 64) throw InputError("Collada " + name_of(prim) + " has an input at offset " + std::to_string(off));
    if (bound.size() <= off) bound.resize(off + 1, limit + 1);
    const std::string src = target(in, "source");
    const auto& table = std::strcmp(in.attribute("semantic").value(), "VERTEX") == 0 ? t.vertices_count : t.source_count;
    if (const auto it = table.find(src); it != table.end()) bound[off] = std::min(bound[off], it->second);
  }
  const std::size_t stride = std::max<std::size_t>(bound.size(), 1);
  const auto check_list = [&](const pugi::xml_node& list, bool indices) {
    std::size_t k = 0;
    for_each_token(list.child_value(), [&](std::string_view tok) {
      const auto v = whole(tok);
      if (!v) throw InputError("Collada " + name_of(prim) + " <" + list.name() + "> holds '" + printable(tok, 40) + "', not an index");
      const std::uint64_t b = indices && !bound.empty() ? bound[k % stride] : limit + 1;
      if (*v >= b)
        throw InputError("Collada " + name_of(prim) + " <" + list.name() + "> index " + std::to_string(*v) +
                         (b > limit ? " is more than the file could hold" : " is past its source of " + std::to_string(b)));
      ++k;
      return true;
    });
  };
  std::vector<pugi::xml_node> stack{prim};
  while (!stack.empty()) {  // <p> and <vcount> directly, and <ph>'s <p> and <h> in <polygons>
    const pugi::xml_node n = stack.back();
    stack.pop_back();
    for (pugi::xml_node c = n.first_child(); c; c = c.next_sibling()) {
      const std::string_view cn = c.name();
      if (cn == "p" || cn == "h") check_list(c, true);
      else if (cn == "vcount") check_list(c, false);
      else if (cn == "ph") stack.push_back(c);
    }
  }
}

}  // namespace

void check_collada(std::string_view text) {
  pugi::xml_document doc;
  const pugi::xml_parse_result parsed = doc.load_buffer(text.data(), text.size(), pugi::parse_default);
  if (!parsed)
    throw InputError(std::string("Collada file is not well-formed XML (") + parsed.description() + " at byte " +
                     std::to_string(parsed.offset) + ")");
  const std::uint64_t limit = text.size();
  Tables t;
  gather(doc.document_element(), limit, t);
  check_accessors(t);
  for (const pugi::xml_node& prim : t.primitives) check_primitive(prim, t, limit);
}

}  // namespace inspire
