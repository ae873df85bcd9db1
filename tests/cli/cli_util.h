// Shared by the CLI tests: running the built `inspire` binary (INSPIRE_EXE) and reading back
// what it wrote. Header-only; each test executable is one process with its own scratch folder.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace inspire::test {

// What one run of the binary gave: exit code, stdout, stderr.
struct RunResult {
  int code;
  std::string out, err;
};

// A file's bytes as they are.
inline std::string slurp_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// A scratch folder of this process under <temp>/<suite>: ctest runs each test in its own
// process, in parallel.
inline std::filesystem::path process_dir(const std::string& suite) {
  const std::filesystem::path d = std::filesystem::temp_directory_path() / suite / ("run" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

// Runs the inspire binary with `args` (a shell-quoted string, stdin empty), capturing stdout
// and stderr in numbered files under `dir`.
inline RunResult run_inspire_in(const std::filesystem::path& dir, const std::string& args) {
  static int counter = 0;
  const std::filesystem::path out = dir / ("out" + std::to_string(counter) + ".txt");
  const std::filesystem::path err = dir / ("err" + std::to_string(counter++) + ".txt");
  const std::string cmd = std::string(INSPIRE_EXE) + " " + args + " >" + out.string() + " 2>" + err.string() + " </dev/null";
  const int status = std::system(cmd.c_str());
  return {WEXITSTATUS(status), slurp_bytes(out), slurp_bytes(err)};
}

}  // namespace inspire::test
