// Shared by the fuzz targets: a fuzz input is one byte choosing the file's extension (the
// reader Assimp picks), then the file's bytes, written to a private temporary file.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace inspire::fuzz {

inline constexpr const char* kExtensions[] = {"obj", "off", "ply", "stl", "glb", "gltf", "fbx", "dae", "3ds"};
inline constexpr std::size_t kExtensionCount = sizeof(kExtensions) / sizeof(kExtensions[0]);

// Writes data[1..] to <temp>/inspire-fuzz-<pid>/input.<ext>, ext chosen by data[0]; returns
// the path, or an empty path for an empty input.
inline std::filesystem::path write_input(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return {};
  static const std::filesystem::path dir = [] {
    const auto d = std::filesystem::temp_directory_path() / ("inspire-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  const std::filesystem::path p = dir / (std::string("input.") + kExtensions[data[0] % kExtensionCount]);
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data + 1),
                                                            static_cast<std::streamsize>(size - 1));
  return p;
}

}  // namespace inspire::fuzz
