#include "core/tunables.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "core/error.h"

namespace inspire {

namespace {

template <class T>
void add_entry(std::vector<Tunables::Entry>& entries, std::string name, T* field, std::string meaning) {
  if (!field || name.empty()) throw std::invalid_argument("Tunables::add: empty name or null field");
  for (const auto& e : entries)
    if (e.name == name) throw std::invalid_argument("Tunables::add: " + name + " bound twice");
  entries.push_back({std::move(name), std::move(meaning), field});
}

// Names sharing the key's last dotted part or its first characters: what the user may have meant.
std::string near_names(const std::vector<Tunables::Entry>& entries, const std::string& key) {
  const std::string tail = key.substr(key.rfind('.') == std::string::npos ? 0 : key.rfind('.') + 1);
  std::string out;
  int n = 0;
  for (const auto& e : entries) {
    const bool near = e.name.find(tail) != std::string::npos || e.name.compare(0, std::min<std::size_t>(4, key.size()), key, 0, 4) == 0;
    if (near && n++ < 5) out += (out.empty() ? "" : ", ") + e.name;
  }
  return out.empty() ? "" : " (did you mean " + out + "?)";
}

}  // namespace

std::string Tunables::Entry::value() const {
  return std::visit(
      [](auto* p) -> std::string {
        using T = std::remove_pointer_t<decltype(p)>;
        if constexpr (std::is_same_v<T, bool>) {
          return *p ? "true" : "false";
        } else if constexpr (std::is_same_v<T, float>) {
          std::ostringstream s;
          s << *p;
          return s.str();
        } else {
          return std::to_string(*p);
        }
      },
      field);
}

void Tunables::add(std::string name, float* field, std::string meaning) { add_entry(entries_, std::move(name), field, std::move(meaning)); }
void Tunables::add(std::string name, int* field, std::string meaning) { add_entry(entries_, std::move(name), field, std::move(meaning)); }
void Tunables::add(std::string name, bool* field, std::string meaning) { add_entry(entries_, std::move(name), field, std::move(meaning)); }
void Tunables::add(std::string name, std::int64_t* field, std::string meaning) {
  add_entry(entries_, std::move(name), field, std::move(meaning));
}
void Tunables::add(std::string name, std::uint64_t* field, std::string meaning) {
  add_entry(entries_, std::move(name), field, std::move(meaning));
}

void Tunables::set(const std::string& assignment) {
  const std::size_t eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == assignment.size())
    throw InputError("--set " + assignment + ": expected key=value");
  const std::string key = assignment.substr(0, eq), text = assignment.substr(eq + 1);
  const auto it = std::find_if(entries_.begin(), entries_.end(), [&](const Entry& e) { return e.name == key; });
  if (it == entries_.end()) throw InputError("--set: unknown setting '" + key + "'" + near_names(entries_, key) +
                                            "; --set help lists them");
  const auto bad = [&](const char* what) { return InputError("--set " + key + ": '" + text + "' is not " + what); };
  std::visit(
      [&](auto* p) {
        using T = std::remove_pointer_t<decltype(p)>;
        if constexpr (std::is_same_v<T, bool>) {
          if (text == "true" || text == "1") *p = true;
          else if (text == "false" || text == "0") *p = false;
          else throw bad("true or false");
        } else if constexpr (std::is_same_v<T, float>) {
          std::size_t used = 0;
          float v = 0;
          try {
            v = std::stof(text, &used);
          } catch (const std::exception&) {
            throw bad("a number");
          }
          if (used != text.size() || !std::isfinite(v)) throw bad("a finite number");
          *p = v;
        } else {
          T v{};
          const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
          if (ec != std::errc() || end != text.data() + text.size()) throw bad("a whole number of the field's range");
          *p = v;
        }
      },
      it->field);
}

void Tunables::set_all(const std::vector<std::string>& assignments) {
  for (const std::string& a : assignments) set(a);
}

std::string Tunables::help() const {
  std::string out;
  for (const auto& e : entries_) out += "  " + e.name + " (" + e.value() + "): " + e.meaning + "\n";
  return out;
}

}  // namespace inspire
