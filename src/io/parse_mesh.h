// The mesh parser itself, in the calling process: pre-checks of the file, our own readers where
// Assimp's are wrong, Assimp for the rest. Hostile files can crash or hang a parser, so the
// product calls load_mesh (io/load_mesh.h), which runs this in a worker process; this entry is
// for that worker, the fuzz target and tests.
#pragma once

#include <filesystem>

#include "io/load_mesh.h"

namespace inspire {

// Parses `path` as load_mesh documents, without isolation. PLY and OFF (by extension, or by
// their first word whatever the extension) go to our readers (io/ply_reader.h,
// io/off_reader.h); the other formats of is_mesh_file to Assimp (any other extension is
// refused), after io/header_checks.h, through the file
// system of io/companion_io.h under options.companions. Throws InputError naming the file and
// the problem. Not safe against every hostile file: a parser bug may crash the process.
LoadMeshResult parse_mesh_file(const std::filesystem::path& path, const LoadMeshOptions& options = {});

}  // namespace inspire
