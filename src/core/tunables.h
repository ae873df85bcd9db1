// Named settings reachable without a code edit: an options struct binds its fields under
// dotted names ("consensus.weight"), and `inspire eval ... --set key=value` assigns them.
// Binds pointers: the struct must outlive the registry. Not thread-safe (set up, then read).
#pragma once

#include <cstdint>
#include <string>
#include <variant>
#include <vector>

namespace inspire {

class Tunables {
 public:
  // One bound field.
  struct Entry {
    std::string name;     // dotted key
    std::string meaning;  // one line
    std::variant<float*, int*, bool*, std::int64_t*, std::uint64_t*> field;
    std::string value() const;  // the field's current value as text
  };

  void add(std::string name, float* field, std::string meaning);
  void add(std::string name, int* field, std::string meaning);
  void add(std::string name, bool* field, std::string meaning);
  void add(std::string name, std::int64_t* field, std::string meaning);
  void add(std::string name, std::uint64_t* field, std::string meaning);

  // Assigns "key=value". Throws InputError for a malformed assignment, an unknown key (the
  // message names the closest known ones) or a value that is not of the field's type (floats:
  // finite numbers; ints: integers; bools: true/false/1/0).
  void set(const std::string& assignment);
  // Every assignment in order (the last wins for a repeated key).
  void set_all(const std::vector<std::string>& assignments);

  const std::vector<Entry>& entries() const { return entries_; }
  // The entries as help text: one line each, "name (default value): meaning".
  std::string help() const;

 private:
  std::vector<Entry> entries_;
};

}  // namespace inspire
