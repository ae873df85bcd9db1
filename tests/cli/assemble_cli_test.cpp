// `inspire assemble` end to end: a generated library, a query, suggestions placed and exported;
// every bad input gives one line "inspire: error: ..." and exit 1 (2 for flag syntax).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <string>

#include "assembly/similarity.h"
#include "cli_util.h"
#include "io/export_mesh.h"
#include "io/load_mesh.h"

namespace {
namespace fs = std::filesystem;

using inspire::test::RunResult;

fs::path work_dir() { return inspire::test::process_dir("inspire_assemble_cli_test"); }

RunResult run_inspire(const std::string& args) { return inspire::test::run_inspire_in(work_dir(), args); }

// One generated library (7 part-labeled models) indexed once per process.
struct Fixture {
  fs::path lib, query;
  std::string id;  // a suggestion id of the query's model
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    const fs::path gen = work_dir() / "gen";
    x.lib = work_dir() / "lib.inspire";
    fs::remove_all(gen);
    fs::remove(x.lib);
    EXPECT_EQ(run_inspire("generate-library --out " + gen.string() + " --per-class 1").code, 0);
    const RunResult r = run_inspire("index " + gen.string() + " --library " + x.lib.string() + " --samples 800 -q -j 1");
    EXPECT_EQ(r.code, 0) << r.err;
    // The query: the airplane, moved, rotated and scaled into a frame of its own (OBJ).
    inspire::Mesh m = inspire::load_mesh(gen / "Airplane" / "1.off").mesh;
    inspire::transform_mesh(m, inspire::similarity_matrix(
                                   Eigen::AngleAxisf(0.9f, inspire::Vec3(0.3f, 1, 0.2f).normalized()).toRotationMatrix(),
                                   3.0f, inspire::Vec3(10, -4, 2)));
    x.query = work_dir() / "query.obj";
    inspire::export_meshes({{"query", &m}}, x.query);
    x.id = "1.1";
    return x;
  }();
  return f;
}

std::string base(const std::string& extra) {
  const Fixture& f = fixture();
  return "assemble " + f.query.string() + " --library " + f.lib.string() + " " + extra;
}

TEST(AssembleCli, PlacesGluesMirrorsAndExportsEveryFormat) {
  const Fixture& f = fixture();
  for (const char* ext : {".glb", ".obj", ".fbx"}) {
    const fs::path out = work_dir() / (std::string("composite") + ext);
    const RunResult r = run_inspire(base("--add " + f.id + " --add 1.2 --glue --remesh --mirror --out " + out.string() + " --json"));
    ASSERT_EQ(r.code, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    ASSERT_EQ(j["parts"].size(), 2u);
    for (const auto& p : j["parts"]) {
      EXPECT_EQ(p["placement"], "automatic");
      EXPECT_TRUE(p["confident"].get<bool>()) << p.dump();
      EXPECT_EQ(p["transform"].size(), 4u);
      EXPECT_TRUE(p.contains("glue"));
      EXPECT_TRUE(p.contains("remesh"));
    }
    // The file loads back with the composite's faces, in the query's frame (not the unit cube).
    const inspire::Mesh back = inspire::load_mesh(out).mesh;
    EXPECT_EQ(back.num_faces(), j["faces"].get<long long>()) << ext;
    EXPECT_EQ(static_cast<int>(back.nodes.size()), j["nodes"].get<int>()) << ext;
    const inspire::Mesh q = inspire::load_mesh(f.query).mesh;
    const inspire::Vec3 qlo = q.V.colwise().minCoeff(), blo = back.V.colwise().minCoeff();
    EXPECT_LT((qlo - blo).norm(), 0.3f * (q.V.colwise().maxCoeff() - q.V.colwise().minCoeff()).norm()) << ext;
  }
}

TEST(AssembleCli, GivenTransformIsUsedAsIs) {
  const Fixture& f = fixture();
  const fs::path out = work_dir() / "given.glb";
  const RunResult r = run_inspire(base("--add " + f.id + " --transform \"2 0 0 1 0 2 0 0 0 0 2 0 0 0 0 1\" --out " +
                                       out.string() + " --json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["parts"][0]["placement"], "given");
  EXPECT_FLOAT_EQ(j["parts"][0]["transform"][0][0].get<float>(), 2.0f);
  EXPECT_FLOAT_EQ(j["parts"][0]["transform"][0][3].get<float>(), 1.0f);
}

TEST(AssembleCli, BadInputsGiveOneLineErrors) {
  const Fixture& f = fixture();
  const std::string out = " --out " + (work_dir() / "bad.glb").string();
  struct Case {
    std::string args;
    int code;
    std::string needle;
  };
  const Case cases[] = {
      {base("--add 999.0" + out), 1, "does not exist in library"},
      {base("--add 1.77" + out), 1, "has no segment 77"},
      {base("--add banana" + out), 1, "malformed"},
      {base("--add 1.x" + out), 1, "malformed"},
      {base("--add " + f.id + " --transform \"1 0 0 0 0 1 0 0 0 0 1 0\"" + out), 1, "expected 16 numbers"},
      {base("--add " + f.id + " --transform \"1 0 0 0 0 2 0 0 0 0 1 0 0 0 0 1\"" + out), 1, "not a rotation"},
      {base("--add " + f.id + " --transform \"-1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\"" + out), 1, "reflection"},
      {base("--add " + f.id + " --add 1.2 --transform \"1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\"" + out), 1, "one per --add"},
      {base("--add " + f.id + " --out " + (work_dir() / "x.blend").string()), 1, "no exporter"},
      {base("--add " + f.id + " --out /nonexistent_inspire_dir/x.glb"), 1, "/nonexistent_inspire_dir/x.glb"},
      {"assemble /nonexistent.obj --library " + f.lib.string() + " --add 1.1" + out, 1, "nonexistent.obj"},
      {"assemble " + f.query.string() + " --library /nonexistent.inspire --add 1.1" + out, 1, "nonexistent.inspire"},
      {base(out), 2, "--add"},  // missing required flag: a parse error
      {base("--add " + f.id), 2, "--out"},
  };
  for (const Case& c : cases) {
    const RunResult r = run_inspire(c.args);
    EXPECT_EQ(r.code, c.code) << c.args << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("inspire: error: ", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.args << "\n" << r.err;
  }
  EXPECT_FALSE(fs::exists(work_dir() / "x.blend"));
}

TEST(AssembleCli, FailedAlignmentIsAnExplicitLowConfidenceResult) {
  // A query that is nothing like the library model: the part is still exported, flagged.
  const Fixture& f = fixture();
  inspire::Mesh rod;
  rod.V.resize(8, 3);
  for (int i = 0; i < 8; ++i) rod.V.row(i) = inspire::Vec3((i & 1) ? 50.0f : 0.0f, (i & 2) ? 0.5f : 0.0f, (i & 4) ? 0.5f : 0.0f);
  rod.F.resize(12, 3);
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (int i = 0; i < 6; ++i) {
    rod.F.row(2 * i) << q[i][0], q[i][1], q[i][2];
    rod.F.row(2 * i + 1) << q[i][0], q[i][2], q[i][3];
  }
  const fs::path rod_file = work_dir() / "rod.obj";
  inspire::export_meshes({{"rod", &rod}}, rod_file);
  const fs::path out = work_dir() / "rod_composite.glb";
  const RunResult r = run_inspire("assemble " + rod_file.string() + " --library " + f.lib.string() + " --add " + f.id +
                                  " --out " + out.string() + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["all_confident"].get<bool>());
  EXPECT_FALSE(j["parts"][0]["confident"].get<bool>());
  EXPECT_LT(j["parts"][0]["confidence"].get<double>(), 0.5);
  EXPECT_TRUE(j["parts"][0].contains("message"));
  EXPECT_NE(r.err.find("inspire: warning:"), std::string::npos);
  EXPECT_TRUE(fs::exists(out));
}

}  // namespace
