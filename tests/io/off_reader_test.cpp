#include "io/off_reader.h"

#include <gtest/gtest.h>

#include <string>

#include "core/error.h"

using namespace inspire;

namespace {

std::string error_of(const std::string& bytes) {
  try {
    parse_off(bytes);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

const std::string kSquare = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n";

}  // namespace

TEST(OffReader, HeaderFormsAndFaceOrder) {
  for (const std::string& head : {std::string("OFF\n4 2 0\n"), std::string("OFF 4 2 0\n"), std::string("4 2 0\n"),
                                  std::string("# made by hand\nOFF\n\n4 2 0 # counts\n"), std::string("OFF\r\n4 2 0\r\n")}) {
    const TriangleMesh m = parse_off(head + kSquare + "3 0 1 2\n3 0 2 3\n");
    ASSERT_EQ(m.F.rows(), 2) << head;
    EXPECT_EQ(m.F(1, 0), 0);
    EXPECT_EQ(m.F(1, 1), 2);
    EXPECT_EQ(m.F(1, 2), 3);
    EXPECT_EQ(m.V.rows(), 4);
  }
  EXPECT_TRUE(starts_like_off("# c\nCOFF\n"));
  EXPECT_TRUE(starts_like_off("  NOFF 3 1 0"));
  EXPECT_FALSE(starts_like_off("v 0 0 0\n"));
  EXPECT_FALSE(starts_like_off("OFFSET 1\n"));
}

TEST(OffReader, VertexAndFaceExtrasAreIgnored) {
  // Colours and normals after the coordinates, a colour after a face's indices.
  const TriangleMesh c = parse_off("CNOFF\n3 1 0\n0 0 0 0 0 1 255 0 0\n1 0 0 0 0 1 0 255 0\n0 1 0 0 0 1 0 0 255\n3 0 1 2 0.5 0.5 0.5\n");
  ASSERT_EQ(c.F.rows(), 1);
  EXPECT_FLOAT_EQ(c.V(1, 0), 1);
  // Homogeneous coordinates are divided by w; a 2-dimensional nOFF gets z = 0.
  const TriangleMesh h = parse_off("4OFF\n3 1 0\n0 0 0 2\n4 0 0 2\n0 4 0 4\n3 0 1 2\n");
  EXPECT_FLOAT_EQ(h.V(1, 0), 2);
  EXPECT_FLOAT_EQ(h.V(2, 1), 1);
  const TriangleMesh n = parse_off("nOFF\n2\n3 1 0\n0 0\n1 0\n0 1\n3 0 1 2\n");
  EXPECT_FLOAT_EQ(n.V(2, 1), 1);
  EXPECT_FLOAT_EQ(n.V(2, 2), 0);
}

TEST(OffReader, LargePolygonsAreFannedAndEmptyFacesDropped) {
  // Assimp 5.2 silently dropped faces of more than nine corners, shifting the face order.
  std::string off = "OFF\n12 3 0\n";
  for (int i = 0; i < 12; ++i) off += std::to_string(i) + " " + std::to_string(i % 2) + " 0\n";
  off += "10 0 1 2 3 4 5 6 7 8 9\n0\n3 0 1 11\n";
  const TriangleMesh m = parse_off(off);
  ASSERT_EQ(m.F.rows(), 8 + 1);
  EXPECT_EQ(m.dropped_faces, 1);
  EXPECT_FLOAT_EQ(m.V(m.F(8, 2), 0), 11);
}

TEST(OffReader, BadFilesAreRefused) {
  // Assimp 5.2 clamped an out-of-range index to the last vertex.
  EXPECT_TRUE(contains(error_of("OFF\n4 1 0\n" + kSquare + "3 0 1 7\n"), "face 0 refers to vertex 7; the file has 4 vertices"));
  EXPECT_TRUE(contains(error_of("OFF\n100000000 1 0\n0 0 0\n"), "declares 100000000 vertices"));
  EXPECT_TRUE(contains(error_of("OFF\n4 100000000 0\n" + kSquare), "can hold"));
  EXPECT_TRUE(contains(error_of("OFF\n4 2 0\n" + kSquare + "3 0 1 2\n"), "truncated at face 1"));
  EXPECT_TRUE(contains(error_of("OFF\n4 2 0\n0 0 0\n"), "can hold"));
  EXPECT_TRUE(contains(error_of("OFF BINARY\n4 2 0\n"), "binary"));
  EXPECT_TRUE(contains(error_of("OFF\n-4 2 0\n"), "non-negative integers"));
  EXPECT_TRUE(contains(error_of("OFF\n4 2\n" + kSquare), "OFF header"));
  EXPECT_TRUE(contains(error_of("OFF\n3 1 0\n0 0 0\n1,5 0 0\n0 1 0\n3 0 1 2\n"), "'1,5' where a number belongs"));
  EXPECT_TRUE(contains(error_of("OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n"), "NaN or infinite"));
  EXPECT_TRUE(contains(error_of("OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n"), "fewer than 3 values"));
  EXPECT_TRUE(contains(error_of("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n"), "fewer than its 3 corners"));
  EXPECT_TRUE(contains(error_of("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3.5 0 1 2\n"), "corner count '3.5'"));
  EXPECT_TRUE(contains(error_of("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n"), "after the last face"));
  EXPECT_TRUE(contains(error_of("hello\n"), "does not start with an OFF keyword"));
  EXPECT_TRUE(contains(error_of("OFF\n"), "truncated"));
  EXPECT_TRUE(contains(error_of(std::string(1 << 20, '\0')), "does not start"));
}
