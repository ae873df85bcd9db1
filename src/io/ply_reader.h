// A strict reader of PLY (Stanford polygon) files: ascii, binary_little_endian and
// binary_big_endian. Of the file it uses the "vertex" element's x, y and z and the "face"
// element's vertex_indices (or vertex_index) list; every other element and property is read
// past by its declared type. Anything the header and the data do not agree on is an error, never
// a guess: data starts right after the one newline (LF or CRLF) ending "end_header", counts are
// checked against the bytes left before anything is allocated, and list counts, indices and
// coordinates are validated as they are read.
#pragma once

#include <string_view>

#include "io/polygon_soup.h"

namespace inspire {

// Parses the whole content of a PLY file. Throws InputError with a one-line message naming the
// problem (not the file; the caller adds it) for: a missing or malformed header, an unknown
// type or keyword, no vertex element with x, y and z, no face element with an integer index
// list, counts the data cannot hold, negative or non-integer list counts, truncated data, data
// left after the last element, an index out of range, a NaN or infinite coordinate, and more
// than max_faces triangles. Reentrant; the bytes are only read.
TriangleMesh parse_ply(std::string_view bytes, const SoupReadOptions& options = {});

}  // namespace inspire
