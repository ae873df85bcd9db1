#include "io/collada_checks.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "core/error.h"
#include "io/parse_mesh.h"

namespace fs = std::filesystem;
using namespace inspire;

namespace {

// A tetrahedron, as tests/fuzz/corpus/tetra.dae.
const std::string kTetra =
    "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n"
    "<COLLADA xmlns=\"http://www.collada.org/2005/11/COLLADASchema\" version=\"1.4.1\">\n"
    " <asset><unit name=\"meter\" meter=\"1\"/><up_axis>Y_UP</up_axis></asset>\n"
    " <library_geometries><geometry id=\"g\" name=\"tetra\"><mesh>\n"
    "  <source id=\"p\"><float_array id=\"pa\" count=\"12\">0 0 0 1 0 0 0 1 0 0 0 1</float_array>\n"
    "   <technique_common><accessor source=\"#pa\" count=\"4\" stride=\"3\">\n"
    "    <param name=\"X\" type=\"float\"/><param name=\"Y\" type=\"float\"/><param name=\"Z\" type=\"float\"/>\n"
    "   </accessor></technique_common></source>\n"
    "  <vertices id=\"v\"><input semantic=\"POSITION\" source=\"#p\"/></vertices>\n"
    "  <triangles count=\"4\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 2 1 0 1 3 0 3 2 1 2 3</p></triangles>\n"
    " </mesh></geometry></library_geometries>\n"
    " <library_visual_scenes><visual_scene id=\"s\"><node name=\"tetra\">\n"
    "  <instance_geometry url=\"#g\"/></node></visual_scene></library_visual_scenes>\n"
    " <scene><instance_visual_scene url=\"#s\"/></scene>\n"
    "</COLLADA>\n";

std::string with(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

std::string error_of(const std::string& text) {
  try {
    check_collada(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

}  // namespace

TEST(ColladaChecks, AWellFormedTetrahedronPasses) {
  EXPECT_EQ(error_of(kTetra), "");
  // Several inputs at two offsets, each index checked against its own source.
  const std::string two = with(kTetra, "<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 2 1 0 1 3 0 3 2 1 2 3</p>",
                               "<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><input semantic=\"NORMAL\" source=\"#p\" "
                               "offset=\"1\"/><p>0 0 2 1 1 2 0 3 1 3 3 0 0 0 3 1 2 2 1 0 2 1 3 3</p>");
  EXPECT_EQ(error_of(two), "");
}

TEST(ColladaChecks, ArrayCountsMustBeWholeNumbersItHolds) {
  EXPECT_TRUE(contains(error_of(with(kTetra, "count=\"12\"", "count=\"nan\"")), "count='nan', not a whole number"));
  EXPECT_TRUE(contains(error_of(with(kTetra, "count=\"12\"", "coont=\"12\"")), "<float_array> 'pa' has no count"));
  EXPECT_TRUE(contains(error_of(with(kTetra, "count=\"12\"", "count=\"13\"")), "declares 13 values but holds 12"));
  EXPECT_TRUE(contains(error_of(with(kTetra, "count=\"12\"", "count=\"99999999\"")), "more than a file of"));
}

TEST(ColladaChecks, AccessorsStayInsideTheirArrays) {
  EXPECT_TRUE(contains(error_of(with(kTetra, "count=\"4\" stride=\"3\"", "count=\"5\" stride=\"3\"")),
                       "reads 15 values of an array of 12"));
  EXPECT_TRUE(contains(error_of(with(kTetra, "count=\"4\" stride=\"3\"", "count=\"4\" stride=\"0\"")), "stride 0"));
  EXPECT_TRUE(contains(error_of(with(kTetra, "count=\"4\" stride=\"3\"", "count=\"4\" stride=\"-3\"")), "not a whole number"));
}

TEST(ColladaChecks, PrimitiveIndicesStayInsideTheirSources) {
  EXPECT_TRUE(contains(error_of(with(kTetra, "<p>0 2 1", "<p>0 2 4")), "index 4 is past its source of 4"));
  const std::string huge(64, '9');
  EXPECT_TRUE(contains(error_of(with(kTetra, "<p>0 2 1", "<p>0 2 " + huge)), "not an index"));
  EXPECT_TRUE(contains(error_of(with(kTetra, "<p>0 2 1", "<p>0 2 1.5")), "'1.5', not an index"));
  // With two inputs, the token at the NORMAL offset is checked against the 4 normals.
  const std::string two = with(kTetra, "<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 2 1 0 1 3 0 3 2 1 2 3</p>",
                               "<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><input semantic=\"NORMAL\" source=\"#p\" "
                               "offset=\"1\"/><p>0 0 2 7 1 2</p>");
  EXPECT_TRUE(contains(error_of(two), "index 7 is past its source of 4"));
}

TEST(ColladaChecks, MalformedXmlIsRefused) {
  EXPECT_TRUE(contains(error_of(kTetra.substr(0, kTetra.size() / 2)), "not well-formed XML"));
  EXPECT_TRUE(contains(error_of(std::string(4096, '\0')), "not well-formed XML"));
}

// The Collada files that crashed Assimp in the worker during fuzzing are refused in process now,
// before Assimp reads them (parse_mesh_file without the worker: a crash would end this test).
TEST(ColladaChecks, FuzzCrashersAreRefusedBeforeAssimp) {
  const fs::path dir = fs::path(INSPIRE_SOURCE_DIR) / "tests/fuzz/corpus/crashers";
  LoadMeshOptions in_process;
  in_process.isolate = false;
  int seen = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".dae") continue;
    ++seen;
    try {
      parse_mesh_file(e.path(), in_process);
      ADD_FAILURE() << e.path() << " was read";
    } catch (const InputError& err) {
      EXPECT_TRUE(contains(err.what(), "Collada")) << err.what();
    }
  }
  EXPECT_GE(seen, 6);
  // And the good tetrahedron still reads.
  EXPECT_EQ(parse_mesh_file(fs::path(INSPIRE_SOURCE_DIR) / "tests/fuzz/corpus/tetra.dae", in_process).mesh.num_faces(), 4);
}
