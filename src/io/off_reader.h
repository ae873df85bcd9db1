// A strict reader of OFF (Object File Format) meshes in text form: the optional keyword
// [ST][C][N][4][n]OFF, the counts "vertices faces edges", one vertex per line, then one face per
// line ("k i1 ... ik", any k, anything after the indices such as a colour ignored); '#' starts a
// comment. Of a vertex line it takes the coordinates (divided by w for 4OFF, missing ones zero
// for nOFF of dimension 1 or 2) and ignores what follows (normals, colours, texture
// coordinates). Header counts are checked against the bytes left before anything is allocated;
// an index out of range or a short line is an error, never clamped or skipped.
#pragma once

#include <string_view>

#include "io/polygon_soup.h"

namespace inspire {

// Parses the whole content of an OFF file. Throws InputError with a one-line message naming the
// problem (not the file; the caller adds it) for: a missing or malformed header, binary OFF,
// counts the data cannot hold, a vertex or face line with too few values or a value that is not
// a number, an index out of range, a NaN or infinite coordinate, data after the last face, and
// more than max_faces triangles. Reentrant; the bytes are only read.
TriangleMesh parse_off(std::string_view bytes, const SoupReadOptions& options = {});

// True when `head`, the start of a file, begins (after comments and blank space) with an OFF
// keyword such as "OFF", "COFF" or "NOFF".
bool starts_like_off(std::string_view head);

}  // namespace inspire
