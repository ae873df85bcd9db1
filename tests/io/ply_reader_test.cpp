#include "io/ply_reader.h"

#include <gtest/gtest.h>

#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "core/error.h"

using namespace inspire;

namespace {

// Appends a scalar in the given byte order.
template <class T>
void put(std::string& s, T v, bool big_endian) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big_endian != (std::endian::native == std::endian::big))
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  s.append(reinterpret_cast<const char*>(b), sizeof(T));
}

float float_bits(std::uint32_t bits) { return std::bit_cast<float>(bits); }

std::string error_of(const std::string& bytes, const SoupReadOptions& o = {}) {
  try {
    parse_ply(bytes, o);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

const char* kTriHeader =
    "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 1\nproperty list uchar int vertex_indices\nend_header\n";

// A binary PLY of a tetrahedron whose first data byte is `first_byte` (a whitespace byte that
// Assimp 5.2 would skip), with the coordinates it holds.
std::string tetra_binary(bool big_endian, unsigned char first_byte, std::vector<float>& coords) {
  // The first float's first byte in file order: its low byte (little endian) or high byte (big).
  const float a = big_endian ? float_bits(std::uint32_t{first_byte} << 24 | 0x3c0000u) : float_bits(0x3f800000u | first_byte);
  coords = {a, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  std::string s = std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
                  " 1.0\ncomment first data byte is whitespace\nelement vertex 4\nproperty float x\nproperty float y\n"
                  "property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n";
  for (float c : coords) put(s, c, big_endian);
  const int tris[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  for (const auto& t : tris) {
    put<std::uint8_t>(s, 3, big_endian);
    for (int v : t) put<std::int32_t>(s, v, big_endian);
  }
  return s;
}

}  // namespace

TEST(PlyReader, BinaryWhoseFirstDataByteIsWhitespaceReadsWhatWasWritten) {
  for (bool big : {false, true}) {
    for (unsigned char b : {0x0a, 0x09, 0x0d, 0x20}) {
      std::vector<float> coords;
      const std::string bytes = tetra_binary(big, b, coords);
      ASSERT_EQ(static_cast<unsigned char>(bytes[bytes.find("end_header\n") + 11]), b);
      SoupReadOptions keep;
      keep.weld = false;
      const TriangleMesh g = parse_ply(bytes, keep);
      ASSERT_EQ(g.V.rows(), 4);
      ASSERT_EQ(g.F.rows(), 4);
      for (int v = 0; v < 4; ++v)
        for (int k = 0; k < 3; ++k) EXPECT_EQ(g.V(v, k), coords[static_cast<std::size_t>(3 * v + k)]) << big << " " << int(b);
      EXPECT_EQ(g.F(1, 0), 0);
      EXPECT_EQ(g.F(1, 1), 1);
      EXPECT_EQ(g.F(1, 2), 3);
      // Welded, the same four vertices stay (all distinct), in the order the faces use them.
      const TriangleMesh w = parse_ply(bytes);
      EXPECT_EQ(w.V.rows(), 4);
      EXPECT_EQ(w.V(0, 0), coords[0]);
    }
  }
}

TEST(PlyReader, CrlfHeaderAndBinaryDataStartingWithNewline) {
  std::vector<float> coords;
  std::string bytes = tetra_binary(false, 0x0a, coords);
  // Same file with CRLF header lines: one CRLF after end_header, then the data.
  std::string crlf;
  const std::size_t data = bytes.find("end_header\n") + 11;
  for (std::size_t i = 0; i < data; ++i) {
    if (bytes[i] == '\n') crlf += '\r';
    crlf += bytes[i];
  }
  crlf += bytes.substr(data);
  const TriangleMesh g = parse_ply(crlf);
  ASSERT_EQ(g.F.rows(), 4);
  EXPECT_EQ(g.V(0, 0), coords[0]);
}

TEST(PlyReader, AsciiWithExtraPropertiesAndElements) {
  const std::string ply =
      "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info nothing\r\n"
      "element vertex 4\r\nproperty float nx\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
      "property uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\nproperty float ny\r\n"
      "element face 2\r\nproperty list uchar uint8 flags\r\nproperty list uchar int vertex_indices\r\nproperty int8 tag\r\n"
      "element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\n"
      "end_header\r\n"
      "9 0 0 0 255 0 0 9\r\n9 1 0 0 0 255 0 9\r\n\r\n9 0 1 0 0 0 255 9\r\n9 0 0 1 1 2 3 9\r\n"
      "2 7 7 3 0 1 2 -1\r\n0 3 0 1 3 5\r\n"
      "0 1\r\n";
  const TriangleMesh g = parse_ply(ply);
  ASSERT_EQ(g.F.rows(), 2);
  ASSERT_EQ(g.V.rows(), 4);
  // Face 1 is (0, 1, 3): the origin, x and z.
  const Eigen::Vector3f sum = g.V.row(g.F(1, 0)) + g.V.row(g.F(1, 1)) + g.V.row(g.F(1, 2));
  EXPECT_FLOAT_EQ(sum.x(), 1);
  EXPECT_FLOAT_EQ(sum.y(), 0);
  EXPECT_FLOAT_EQ(sum.z(), 1);
}

TEST(PlyReader, BinaryOfEveryScalarTypeSkipsWhatItDoesNotUse) {
  for (bool big : {false, true}) {
    std::string s = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\nelement material 1\nproperty uint16 id\n"
                    "element vertex 3\nproperty char a\nproperty uchar b\nproperty short c\nproperty ushort d\n"
                    "property double x\nproperty int e\nproperty uint f\nproperty float32 y\nproperty int16 z\n"
                    "property float64 g\nproperty list uint8 float32 uv\n"
                    "element face 2\nproperty list ushort uint vertex_index\nproperty list int int16 other\n"
                    "element edge 1\nproperty list uchar int vertex_indices\nend_header\n";
    put<std::uint16_t>(s, 7, big);
    const double xs[3] = {0.5, 1.25, -2};
    const float ys[3] = {0, 1, 2};
    const std::int16_t zs[3] = {-3, 4, 5};
    for (int v = 0; v < 3; ++v) {
      put<std::int8_t>(s, -1, big);
      put<std::uint8_t>(s, 200, big);
      put<std::int16_t>(s, -300, big);
      put<std::uint16_t>(s, 60000, big);
      put<double>(s, xs[v], big);
      put<std::int32_t>(s, -7, big);
      put<std::uint32_t>(s, 7, big);
      put<float>(s, ys[v], big);
      put<std::int16_t>(s, zs[v], big);
      put<double>(s, 1e300, big);
      put<std::uint8_t>(s, 2, big);
      put<float>(s, 0.25f, big);
      put<float>(s, 0.75f, big);
    }
    for (int f = 0; f < 2; ++f) {
      put<std::uint16_t>(s, 3, big);
      for (std::uint32_t v : {0u, f == 0 ? 1u : 2u, f == 0 ? 2u : 1u}) put<std::uint32_t>(s, v, big);
      put<std::int32_t>(s, 1, big);
      put<std::int16_t>(s, 99, big);
    }
    put<std::uint8_t>(s, 2, big);
    put<std::int32_t>(s, 0, big);
    put<std::int32_t>(s, 1, big);
    SoupReadOptions keep;
    keep.weld = false;
    const TriangleMesh g = parse_ply(s, keep);
    ASSERT_EQ(g.V.rows(), 3);
    ASSERT_EQ(g.F.rows(), 2);
    for (int v = 0; v < 3; ++v) {
      EXPECT_EQ(g.V(v, 0), static_cast<float>(xs[v]));
      EXPECT_EQ(g.V(v, 1), ys[v]);
      EXPECT_EQ(g.V(v, 2), static_cast<float>(zs[v]));
    }
    EXPECT_EQ(g.F(1, 1), 2);
  }
}

TEST(PlyReader, PolygonsBecomeFansInFileOrderAndShortFacesAreDropped) {
  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 4\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n2 1 0\n"
      "4 0 1 2 3\n2 0 1\n5 1 4 5 2 3\n3 0 2 3\n";
  const TriangleMesh g = parse_ply(ply, SoupReadOptions{false, 100});
  ASSERT_EQ(g.F.rows(), 2 + 3 + 1);
  EXPECT_EQ(g.dropped_faces, 1);
  const int want[6][3] = {{0, 1, 2}, {0, 2, 3}, {1, 4, 5}, {1, 5, 2}, {1, 2, 3}, {0, 2, 3}};
  for (int f = 0; f < 6; ++f)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(g.F(f, k), want[f][k]) << "face " << f;
  EXPECT_NE(error_of(ply, SoupReadOptions{false, 5}).find("more than 5 faces"), std::string::npos);
}

TEST(PlyReader, WeldJoinsEqualCoordinatesAndDropsUnusedVertices) {
  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n5 5 5\n1 0 0\n0 1 -0\n3 0 1 2\n3 0 4 5\n";
  const TriangleMesh w = parse_ply(ply);
  EXPECT_EQ(w.V.rows(), 3);
  EXPECT_EQ(w.F(1, 1), w.F(0, 1));
  EXPECT_EQ(w.F(1, 2), w.F(0, 2));
  SoupReadOptions keep;
  keep.weld = false;
  EXPECT_EQ(parse_ply(ply, keep).V.rows(), 6);
}

TEST(PlyReader, NonIntegerListCountIsRefused) {
  // The 196-byte file that made Assimp's triangulation abort.
  std::string ply = "ply\nformat ascii 1.0\n";
  const std::string rest = std::string(kTriHeader) + "0 0 0\n1 0 0\n0 1 0\n0.5 1 2 3\n";
  const std::size_t pad = 196 - ply.size() - rest.size() - std::string("comment \n").size();
  ply += "comment " + std::string(pad, 'x') + "\n" + rest;
  ASSERT_EQ(ply.size(), 196u);
  const std::string e = error_of(ply);
  EXPECT_TRUE(contains(e, "'0.5'")) << e;
  EXPECT_TRUE(contains(e, "not a non-negative integer")) << e;
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\n" + std::string(kTriHeader) + "0 0 0\n1 0 0\n0 1 0\n-3 0 1 2\n"),
                       "list count"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\n" + std::string(kTriHeader) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2.0\n"),
                       "vertex index '2.0'"));
}

TEST(PlyReader, TruncatedDataIsRefused) {
  std::vector<float> coords;
  const std::string full = tetra_binary(false, 0x0a, coords);
  for (std::size_t cut : {std::size_t{1}, std::size_t{5}, std::size_t{13}, std::size_t{30}, full.size() - full.find("end_header\n") - 12}) {
    const std::string e = error_of(full.substr(0, full.size() - cut));
    EXPECT_TRUE(contains(e, "truncated") || contains(e, "can hold")) << cut << ": " << e;
  }
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\n" + std::string(kTriHeader) + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n"),
                       "fewer values"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\n" + std::string(kTriHeader) + "0 0 0\n1 0 0\n"), "can hold"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"), "end_header"));
}

TEST(PlyReader, CountsTheDataCannotHoldAreRefusedBeforeAllocating) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string e = error_of(
      "ply\nformat binary_little_endian 1.0\nelement vertex 100000000\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" + std::string(64, '\0'));
  const std::string a = error_of(
      "ply\nformat ascii 1.0\nelement vertex 100000000\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 18446744073709551615\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n");
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("two headers declaring 1e8 vertices refused in %.3f ms\n", ms);
  EXPECT_TRUE(contains(e, "100000000")) << e;
  EXPECT_TRUE(contains(e, "can hold")) << e;
  EXPECT_TRUE(contains(a, "can hold")) << a;
  // A binary list count larger than what is left.
  std::string big = "ply\nformat binary_little_endian 1.0\n" + std::string(kTriHeader);
  for (int i = 0; i < 9; ++i) put<float>(big, 0.0f, false);
  put<std::uint8_t>(big, 255, false);
  put<std::int32_t>(big, 0, false);
  EXPECT_TRUE(contains(error_of(big), "truncated"));
}

TEST(PlyReader, MalformedHeadersAreRefused) {
  const std::string v3 = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
  const std::string f1 = "element face 1\nproperty list uchar int vertex_indices\n";
  const std::string data = "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  EXPECT_TRUE(contains(error_of(std::string(2 << 20, '\0')), "does not start with the line 'ply'"));
  EXPECT_TRUE(contains(error_of("ply\n" + v3 + f1 + data), "no format"));
  EXPECT_TRUE(contains(error_of("ply\nformat binary_middle_endian 1.0\n" + v3 + f1 + data), "format"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\nproperty float x\n" + v3 + f1 + data), "before any element"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\nelement vertex -3\n" + f1 + data), "not a non-negative integer"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\nelement vertex 3\nproperty float128 x\n" + f1 + data), "unknown type"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\n" + v3 + "element face 1\nproperty list float int vertex_indices\n" + data),
                       "non-integer count type"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\n" + v3 + "element face 1\nproperty list uchar float vertex_indices\n" + data),
                       "non-integer items"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n" + f1 + data),
                       "lacks an x, y or z"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\n" + v3 + data.substr(0, 11)), "no face element"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\n" + v3 + "bogus line\n" + f1 + data), "unknown keyword"));
  EXPECT_TRUE(contains(error_of("ply\nformat ascii 1.0\n" + v3 + v3 + f1 + data), "twice"));
  // The same header and data load.
  EXPECT_EQ(parse_ply("ply\nformat ascii 1.0\n" + v3 + f1 + data).F.rows(), 1);
}

TEST(PlyReader, BadValuesAreRefused) {
  const std::string head = "ply\nformat ascii 1.0\n" + std::string(kTriHeader);
  EXPECT_TRUE(contains(error_of(head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"), "refers to vertex 3; the file has 3 vertices"));
  EXPECT_TRUE(contains(error_of(head + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"), "refers to vertex -1"));
  EXPECT_TRUE(contains(error_of(head + "0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n"), "NaN or infinite"));
  EXPECT_TRUE(contains(error_of(head + "0 0 0\n1e39 0 0\n0 1 0\n3 0 1 2\n"), "NaN or infinite"));
  EXPECT_TRUE(contains(error_of(head + "0 0 0\n1 0 0 7\n0 1 0\n3 0 1 2\n"), "more values"));
  EXPECT_TRUE(contains(error_of(head + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n"), "where a number belongs"));
  EXPECT_TRUE(contains(error_of(head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n0 0 0\n"), "after the last element"));

  std::string bin = "ply\nformat binary_big_endian 1.0\n" + std::string(kTriHeader);
  for (float c : {0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f, std::numeric_limits<float>::quiet_NaN(), 0.0f}) put(bin, c, true);
  std::string face;
  put<std::uint8_t>(face, 3, true);
  for (int v : {0, 1, 2}) put<std::int32_t>(face, v, true);
  EXPECT_TRUE(contains(error_of(bin + face), "vertex 2 has a NaN"));
  std::string signed_count = "ply\nformat binary_little_endian 1.0\n" + std::string(kTriHeader);
  signed_count.replace(signed_count.find("uchar int"), 5, "char");
  for (int i = 0; i < 9; ++i) put<float>(signed_count, 1.0f, false);
  put<std::int8_t>(signed_count, -1, false);
  put<std::int32_t>(signed_count, 0, false);
  EXPECT_TRUE(contains(error_of(signed_count), "negative list count -1"));
  std::string trailing = "ply\nformat binary_little_endian 1.0\n" + std::string(kTriHeader);
  for (int i = 0; i < 9; ++i) put<float>(trailing, static_cast<float>(i % 2), false);
  put<std::uint8_t>(trailing, 3, false);
  for (int v : {0, 1, 2}) put<std::int32_t>(trailing, v, false);
  EXPECT_EQ(parse_ply(trailing).F.rows(), 1);
  EXPECT_TRUE(contains(error_of(trailing + "xy"), "2 bytes after the last element"));
}
