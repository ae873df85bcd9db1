// The file system Assimp sees while it imports one mesh file: the file itself, and (when allowed)
// companion files inside the file's own folder, such as an OBJ's .mtl or a glTF's .bin. A file
// from anywhere must not make the importer read anything else on the machine, so every other
// request is refused and remembered for the error message. Embedded glTF buffers and data: URIs
// never reach the file system and are unaffected.
#pragma once

#include <assimp/IOStream.hpp>
#include <assimp/IOSystem.hpp>

#include <cstddef>
#include <deque>
#include <filesystem>
#include <string>
#include <vector>

#include "io/load_mesh.h"

namespace inspire {

// Lets Assimp open `main` (the path exactly as given to Importer::ReadFile, or the same file by
// another name) and, under CompanionFiles::kSameFolder, a companion only when all of these hold:
// the reference is relative, has no ".." component, resolves (links followed) to a path inside
// the folder of `main` (subfolders included), and names a regular file (no device, fifo or
// directory). Under CompanionFiles::kNone nothing but `main` opens. Files open read-only; write
// requests are refused. A companion that does not exist is not a refusal: Exists() is false and
// Open() returns null, as for a missing file. Give an instance to Importer::SetIOHandler (the
// importer then owns it); one instance serves one import and is not thread-safe.
class CompanionIOSystem : public Assimp::IOSystem {
 public:
  CompanionIOSystem(std::filesystem::path main, CompanionFiles policy);

  bool Exists(const char* file) const override;
  char getOsSeparator() const override { return '/'; }
  Assimp::IOStream* Open(const char* file, const char* mode = "rb") override;
  void Close(Assimp::IOStream* stream) override;

  // Why each refused request was refused, in request order, as text that follows "<file>: ",
  // e.g. "refers to '../../etc/passwd' outside its folder; refused".
  const std::vector<std::string>& refusals() const { return refusals_; }

 private:
  enum class Verdict { kSelf, kAllowed, kMissing, kRefused };
  // Decides on a request; on kSelf (the main file) and kAllowed (a companion) sets `resolved` to
  // the path to open.
  Verdict judge(const std::string& request, std::filesystem::path& resolved) const;
  Verdict judge_request(const std::string& request, std::filesystem::path& resolved) const;
  void refuse(std::string why) const;

  static constexpr std::size_t kRecent = 16;  // requests remembered to recognize Assimp's retries

  std::string main_;               // as given
  std::string folder_prefix_;      // main_'s folder as Assimp prefixes it ("" or ending in '/')
  std::filesystem::path folder_;   // canonical folder of main_ (empty if it cannot be resolved)
  CompanionFiles policy_;
  mutable std::vector<std::string> refusals_;  // Exists() is const in Assimp's interface
  mutable std::deque<std::string> recent_;     // the last kRecent requests
};

}  // namespace inspire
