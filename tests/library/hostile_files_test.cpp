// Hostile files through the product's entry points, load_mesh (parsed in a worker process) and
// the indexer: every file of the committed fuzz corpus (tests/fuzz/corpus, with each crasher
// found) and the cases of issue 27 give a mesh or one clean InputError naming the file, never
// a crash of the caller; a folder holding them indexes its good files and lists each bad one.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/load_mesh.h"
#include "library/indexer.h"
#include "library/store.h"

using namespace inspire;
namespace fs = std::filesystem;

namespace {

fs::path corpus_dir() { return fs::path(INSPIRE_SOURCE_DIR) / "tests" / "fuzz" / "corpus"; }

fs::path scratch() {
  const fs::path d = fs::temp_directory_path() / ("inspire_hostile_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

void write(const fs::path& p, const std::string& bytes) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << bytes;
}

std::string le32(std::uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); }

// A GLB whose one buffer lives in another file, `uri`.
std::string glb_with_external_buffer(const std::string& uri) {
  std::string js = R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
                   R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
                   R"("buffers":[{"uri":")" + uri + R"(","byteLength":36}],)"
                   R"("bufferViews":[{"buffer":0,"byteLength":36}],)"
                   R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,1]}]})";
  while (js.size() % 4) js += ' ';
  const std::string body = le32(static_cast<std::uint32_t>(js.size())) + le32(0x4E4F534A) + js;
  return le32(0x46546C67) + le32(2) + le32(static_cast<std::uint32_t>(12 + body.size())) + body;
}

const std::string kPlyHead =
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 1\nproperty list uchar int vertex_indices\nend_header\n";

// The cases issue 27 names, by file name.
std::map<std::string, std::string> issue_cases() {
  std::map<std::string, std::string> c;
  c["fractional_count.ply"] = kPlyHead + "0 0 0\n1 0 0\n0 1 0\n0.5 1 2 3\n";  // Assimp aborted
  const std::string binary =
      "ply\nformat binary_little_endian 1.0\nelement vertex 300\nproperty float x\nproperty float y\n"
      "property float z\nelement face 100\nproperty list uchar int vertex_indices\nend_header\n";
  c["truncated.ply"] = binary + std::string(500, '\x01');
  c["zeros.ply"] = std::string(2u << 20, '\0');  // Assimp's PLY reader segfaulted
  c["huge_header.ply"] =
      "ply\nformat binary_little_endian 1.0\nelement vertex 100000000\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" + std::string(64, '\0');
  c["huge_header.off"] = "OFF\n100000000 1 0\n0 0 0\n";
  c["external_relative.glb"] = glb_with_external_buffer("../../../../../../../etc/passwd");
  c["external_absolute.glb"] = glb_with_external_buffer("/etc/passwd");
  return c;
}

}  // namespace

TEST(HostileFiles, EveryCorpusFileLoadsOrIsRefusedCleanly) {
  int files = 0, loaded = 0;
  for (const auto& e : fs::recursive_directory_iterator(corpus_dir())) {
    if (!e.is_regular_file() || !is_mesh_file(e.path())) continue;
    ++files;
    try {
      const LoadMeshResult r = load_mesh(e.path());
      EXPECT_GT(r.mesh.num_faces(), 0) << e.path();
      ++loaded;
    } catch (const InputError& err) {
      EXPECT_NE(std::string(err.what()).find(e.path().filename().string()), std::string::npos) << err.what();
    }
  }
  EXPECT_GE(files, 11);  // every format's seed at least
  // The seeds are valid files of every format: all of them load.
  int seeds = 0;
  for (const auto& e : fs::directory_iterator(corpus_dir()))
    if (e.is_regular_file() && is_mesh_file(e.path())) ++seeds;
  EXPECT_GE(loaded, seeds);
}

TEST(HostileFiles, IssueCasesAreRefusedWithOneLineNamingTheFile) {
  const fs::path dir = scratch() / "cases";
  for (const auto& [name, bytes] : issue_cases()) write(dir / name, bytes);
  for (const auto& [name, bytes] : issue_cases()) {
    LoadMeshOptions o;
    o.companions = name.find("external") != std::string::npos ? CompanionFiles::kNone : CompanionFiles::kSameFolder;
    for (CompanionFiles c : {CompanionFiles::kNone, CompanionFiles::kSameFolder}) {
      o.companions = c;
      try {
        const LoadMeshResult r = load_mesh(dir / name, o);
        ADD_FAILURE() << name << " loaded with " << r.mesh.num_faces() << " faces";
      } catch (const InputError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find(name), std::string::npos) << m;
        EXPECT_EQ(m.find('\n'), std::string::npos) << m;
        EXPECT_EQ(m.find("root:"), std::string::npos) << m;  // nothing of /etc/passwd comes back
      }
    }
  }
}

TEST(HostileFiles, AFolderOfThemIndexesTheGoodFilesAndListsEachBadOne) {
  const fs::path dir = scratch() / "folder";
  fs::remove_all(dir);
  for (const auto& [name, bytes] : issue_cases()) write(dir / "Mixed" / name, bytes);
  int good = 0;
  for (const auto& e : fs::directory_iterator(corpus_dir()))
    if (e.is_regular_file() && is_mesh_file(e.path())) {
      fs::copy_file(e.path(), dir / "Mixed" / e.path().filename());
      ++good;
    }
  if (fs::exists(corpus_dir() / "crashers"))
    fs::copy(corpus_dir() / "crashers", dir / "Crashers", fs::copy_options::recursive);
  IndexOptions o;
  o.threads = 2;
  o.analyze.sampling.count = 300;
  const fs::path lib = scratch() / "hostile.inspire";
  fs::remove(lib);
  const IndexResult r = index_library({dir}, lib, o);
  const std::size_t files = collect_mesh_files({dir}).size();
  EXPECT_EQ(static_cast<std::size_t>(r.added + r.failed), files);
  EXPECT_GE(r.added, good);
  EXPECT_GE(r.failed, static_cast<int>(issue_cases().size()));
  for (const auto& [name, bytes] : issue_cases()) {
    const auto it = std::find_if(r.errors.begin(), r.errors.end(),
                                 [&](const IndexFileError& e) { return fs::path(e.path).filename() == name; });
    EXPECT_NE(it, r.errors.end()) << name << " is not listed as refused";
  }
  // A rerun tries none of them again and the library is whole.
  const IndexResult again = index_library({dir}, lib, o);
  EXPECT_EQ(again.failed, 0);
  EXPECT_EQ(again.refused_before, r.failed);
  EXPECT_EQ(again.unchanged, r.added);
}
