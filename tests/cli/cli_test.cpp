// End-to-end tests of the `inspire` binary: exit codes, one-line errors, and that a
// library survives every bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "library/store.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace {

using inspire::test::RunResult;
using inspire::test::slurp_bytes;

RunResult run_inspire(const std::string& args) {
  return inspire::test::run_inspire_in(inspire::test::process_dir("inspire_cli_test"), args);
}

// A fresh folder with a tiny two-class library of OBJ meshes (boxes and spheres).
fs::path make_models(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "inspire_cli_test" / name;
  fs::remove_all(dir);
  fs::create_directories(dir / "Box");
  fs::create_directories(dir / "Ball");
  auto write_obj = [](const fs::path& p, const inspire::Mesh& m) {
    std::ofstream o(p);
    for (int i = 0; i < m.num_vertices(); ++i) o << "v " << m.V(i, 0) << " " << m.V(i, 1) << " " << m.V(i, 2) << "\n";
    for (int f = 0; f < m.num_faces(); ++f) o << "f " << m.F(f, 0) + 1 << " " << m.F(f, 1) + 1 << " " << m.F(f, 2) + 1 << "\n";
  };
  for (int k = 0; k < 3; ++k) {
    write_obj(dir / "Box" / ("box" + std::to_string(k) + ".obj"),
              inspire::test::make_box(inspire::Vec3(0, 0, 0), inspire::Vec3(1.0f + 0.2f * k, 0.3f, 0.3f)));
    write_obj(dir / "Ball" / ("ball" + std::to_string(k) + ".obj"),
              inspire::test::make_sphere(inspire::Vec3(0, 0, 0), 1.0f + 0.1f * k, 3));
  }
  return dir;
}

bool one_line_error(const RunResult& r) {
  return r.code != 0 && r.err.rfind("inspire: error: ", 0) == 0 && r.err.find('\n') == r.err.size() - 1;
}

}  // namespace

TEST(Cli, IndexThenSearchAndIncrementalReindex) {
  const fs::path models = make_models("inc");
  const fs::path lib = models.parent_path() / "inc.inspire";
  fs::remove(lib);
  RunResult r = run_inspire("index " + models.string() + " --library " + lib.string() + " --samples 500 -q --json");
  ASSERT_EQ(r.code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["added"], 6);
  // Unchanged files are skipped by hash.
  r = run_inspire("index " + models.string() + " --library " + lib.string() + " --samples 500 -q --json");
  ASSERT_EQ(r.code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["unchanged"], 6);
  EXPECT_EQ(j["added"], 0);
  // A changed file is re-analyzed, the others are not.
  { std::ofstream(models / "Box" / "box0.obj", std::ios::app) << "# touched\n"; }
  r = run_inspire("index " + models.string() + " --library " + lib.string() + " --samples 500 -q --json");
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["updated"], 1);
  EXPECT_EQ(j["unchanged"], 5);

  r = run_inspire("search " + (models / "Ball" / "ball1.obj").string() + " --library " + lib.string() + " --top 3 --lambda 1 --json");
  ASSERT_EQ(r.code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["results"].size(), 3u);
  EXPECT_EQ(j["results"][0]["class"], "Ball");  // itself, or another ball
  EXPECT_GE(j["results"][0]["similarity"].get<double>(), j["results"][1]["similarity"].get<double>());
}

TEST(Cli, IndexReportsEachBadFileAndGoesOn) {
  const fs::path models = make_models("bad");
  std::ofstream(models / "Box" / "broken.obj") << "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n";
  std::ofstream(models / "Box" / "empty.stl");
  std::ofstream(models / "Box" / "text.ply") << "this is not a mesh";
  const fs::path lib = models.parent_path() / "bad.inspire";
  fs::remove(lib);
  RunResult r = run_inspire("index " + models.string() + " --library " + lib.string() + " --samples 500 -q --json");
  EXPECT_EQ(r.code, 0);  // partial success
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["added"], 6);
  EXPECT_EQ(j["failed"], 3);
  for (const char* name : {"broken.obj", "empty.stl", "text.ply"}) EXPECT_NE(r.err.find(name), std::string::npos) << r.err;
  // Each refused file is listed in the summary too, and a rerun passes them over (unchanged).
  ASSERT_EQ(j["refused"].size(), 3u);
  r = run_inspire("index " + models.string() + " --library " + lib.string() + " --samples 500 -q");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("3 refused before"), std::string::npos) << r.out;
  for (const char* name : {"broken.obj", "empty.stl", "text.ply"}) EXPECT_NE(r.out.find(name), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--retry-failed"), std::string::npos) << r.out;
}

// A hostile file name (terminal escape, bytes that are not UTF-8) and content whose message
// quotes such bytes: the JSON summary stays valid and nothing raw reaches the terminal.
TEST(Cli, HostileNamesAndMessagesStayPrintable) {
  const fs::path models = make_models("hostile_names");
  std::ofstream(models / "Box" / "evil\x1b]0;pwned\x07\xff.ply", std::ios::binary)
      << "ply\nformat \x1b[2J\xff\xfe 1.0\nend_header\n";
  const fs::path lib = models.parent_path() / "hostile_names.inspire";
  fs::remove(lib);
  RunResult r = run_inspire("index " + models.string() + " --library " + lib.string() + " --samples 500 -q --json");
  EXPECT_EQ(r.code, 0) << r.err;
  nlohmann::json j;
  ASSERT_NO_THROW(j = nlohmann::json::parse(r.out)) << r.out;
  EXPECT_EQ(j["failed"], 1);
  EXPECT_EQ(r.err.find('\x1b'), std::string::npos);
  EXPECT_EQ(r.err.find('\x07'), std::string::npos);
  EXPECT_NE(r.err.find("evil"), std::string::npos) << r.err;
}

TEST(Cli, BadInputsGiveOneLineErrorsAndNeverDamageALibrary) {
  const fs::path models = make_models("damage");
  const fs::path lib = models.parent_path() / "damage.inspire";
  fs::remove(lib);
  ASSERT_EQ(run_inspire("index " + models.string() + " --library " + lib.string() + " --samples 500 -q").code, 0);
  const std::string before = slurp_bytes(lib);
  const std::string query = (models / "Ball" / "ball0.obj").string();

  // Missing, empty, corrupt query meshes.
  EXPECT_TRUE(one_line_error(run_inspire("search /nonexistent.obj --library " + lib.string())));
  std::ofstream(models.parent_path() / "empty.obj");
  EXPECT_TRUE(one_line_error(run_inspire("search " + (models.parent_path() / "empty.obj").string() + " --library " + lib.string())));
  // Unknown flags and bad values.
  EXPECT_EQ(run_inspire("search " + query + " --library " + lib.string() + " --bogus").code, 2);
  EXPECT_EQ(run_inspire("search " + query + " --library " + lib.string() + " --lambda 7").code, 2);
  EXPECT_EQ(run_inspire("frobnicate").code, 2);
  EXPECT_EQ(run_inspire("serve --library " + lib.string() + " --warm-up-mb -3").code, 2);  // refused before serving
  // A file that is not ours, as a library, is refused and left untouched.
  const fs::path notours = models.parent_path() / "notours.db";
  std::ofstream(notours) << "just some text, not a library";
  const std::string notours_before = slurp_bytes(notours);
  EXPECT_TRUE(one_line_error(run_inspire("index " + models.string() + " --library " + notours.string() + " -q")));
  EXPECT_TRUE(one_line_error(run_inspire("search " + query + " --library " + notours.string())));
  EXPECT_EQ(slurp_bytes(notours), notours_before);
  // Unwritable library path (its parent is a regular file).
  EXPECT_TRUE(one_line_error(run_inspire("index " + models.string() + " --library " + (notours / "x.inspire").string() + " -q")));
  // Missing library for search.
  EXPECT_TRUE(one_line_error(run_inspire("search " + query + " --library " + (models.parent_path() / "missing.inspire").string())));
  // Input folder that does not exist.
  EXPECT_TRUE(one_line_error(run_inspire("index /nonexistent/folder --library " + lib.string() + " -q")));
  // The real library is unchanged by all of this.
  EXPECT_EQ(slurp_bytes(lib), before);
  RunResult ok = run_inspire("search " + query + " --library " + lib.string() + " --json");
  EXPECT_EQ(ok.code, 0) << ok.err;
}

TEST(Cli, NewerSchemaIsRefused) {
  const fs::path models = make_models("schema");
  const fs::path lib = models.parent_path() / "schema.inspire";
  fs::remove(lib);
  ASSERT_EQ(run_inspire("index " + (models / "Box").string() + " --library " + lib.string() + " --samples 500 -q").code, 0);
  // Bump PRAGMA user_version (header offset 60, big-endian) to a future schema.
  {
    std::fstream f(lib, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(60);
    const char v[4] = {0, 0, 0x7f, 0};
    f.write(v, 4);
  }
  const RunResult r = run_inspire("search " + (models / "Box" / "box1.obj").string() + " --library " + lib.string());
  EXPECT_TRUE(one_line_error(r)) << r.err;
  EXPECT_NE(r.err.find("newer"), std::string::npos) << r.err;
}

TEST(Cli, SuggestWritesPartsManifestAndSheetAndHandlesBadInput) {
  const fs::path dir = fs::temp_directory_path() / "inspire_cli_test" / "suggest";
  fs::remove_all(dir);
  ASSERT_EQ(run_inspire("generate-library --out " + (dir / "lib").string() + " --per-class 2").code, 0);
  const fs::path lib = dir / "lib.inspire";
  RunResult r = run_inspire("index " + (dir / "lib").string() + " --library " + lib.string() + " --samples 1500 -q --json");
  ASSERT_EQ(r.code, 0) << r.err;
  // Query: a library chair (any mesh works; the library model itself is excluded nowhere, so
  // its own parts are matched and other models give the suggestions).
  const fs::path query = dir / "lib" / "Chair" / "7.off";
  ASSERT_TRUE(fs::exists(query));
  const fs::path out = dir / "out";
  r = run_inspire("suggest " + query.string() + " --library " + lib.string() + " --out " + out.string() + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("lack stored removal signatures"), std::string::npos) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j.contains("suggestions"));
  ASSERT_FALSE(j["suggestions"].empty()) << r.out;
  const auto first = j["suggestions"][0];
  for (const char* key : {"id", "model", "segment", "score", "rank", "faces", "bbox", "file"}) EXPECT_TRUE(first.contains(key)) << key;
  // The scale the query was matched at (SuggestOptions::query_scale): in [0.5, 1].
  ASSERT_TRUE(j.contains("query_scale"));
  EXPECT_GE(j["query_scale"].get<double>(), 0.5);
  EXPECT_LE(j["query_scale"].get<double>(), 1.0);
  EXPECT_TRUE(fs::exists(out / first["file"].get<std::string>()));
  EXPECT_TRUE(fs::exists(out / "suggestions.json"));
  EXPECT_TRUE(fs::exists(out / "contact_sheet.png"));
  // The exported suggestion is a mesh with the manifest's face count.
  r = run_inspire("segment " + (out / first["file"].get<std::string>()).string() + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["faces"].get<std::size_t>(), first["faces"].get<std::size_t>());

  // A library indexed before removal signatures existed: the same page, with a note saying how
  // to make it faster; `inspire index` adds them without re-analysing, and the note is gone.
  const fs::path old_lib = dir / "old.inspire";
  fs::copy_file(lib, old_lib);
  EXPECT_GT(inspire::LibraryStore::open(old_lib, inspire::OpenMode::kReadWrite).remove_blob_kind("removal"), 0);
  r = run_inspire("suggest " + query.string() + " --library " + old_lib.string() + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("lack stored removal signatures"), std::string::npos) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["suggestions"].size(), j["suggestions"].size());
  r = run_inspire("index " + (dir / "lib").string() + " --library " + old_lib.string() + " --samples 1500 -q --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto up = nlohmann::json::parse(r.out);
  EXPECT_GT(up["upgraded"].get<int>(), 0) << r.out;
  EXPECT_EQ(up["added"].get<int>() + up["updated"].get<int>() + up["unchanged"].get<int>() + up["failed"].get<int>(), 0) << r.out;
  r = run_inspire("suggest " + query.string() + " --library " + old_lib.string() + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("lack stored removal signatures"), std::string::npos) << r.err;

  // Feedback with an id that does not exist, and a malformed id.
  EXPECT_TRUE(one_line_error(run_inspire("suggest " + query.string() + " --library " + lib.string() + " --more-like 9999.0")));
  EXPECT_TRUE(one_line_error(run_inspire("suggest " + query.string() + " --library " + lib.string() + " --fewer-like wing")));
  // A valid feedback id changes nothing fatal.
  r = run_inspire("suggest " + query.string() + " --library " + lib.string() + " --fewer-like " + first["id"].get<std::string>() + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const auto& s : nlohmann::json::parse(r.out)["suggestions"]) EXPECT_NE(s["id"], first["id"]);
  // A single flat quad: an answer, not a crash.
  const fs::path quad = dir / "quad.obj";
  std::ofstream(quad) << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
  r = run_inspire("suggest " + quad.string() + " --library " + lib.string() + " --json");
  EXPECT_EQ(r.code, 0) << r.err;
  // A library indexed before segmentation existed has nothing to suggest from: clear error.
  EXPECT_TRUE(one_line_error(run_inspire("suggest " + quad.string() + " --library /nonexistent.inspire")));

  // Part completion measured on the index of the folder, with every test listed.
  r = run_inspire("eval suggestion --library-data " + (dir / "lib").string() + " --library " + lib.string() +
                  " --samples 1500 --max-queries 2 --per-test --json -q");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto ev = nlohmann::json::parse(r.out);
  EXPECT_EQ(ev["count"].get<int>(), 2);
  EXPECT_EQ(ev["tests"].size(), 2u);
  EXPECT_TRUE(ev.contains("misses"));
  // The query scale is on by default: every query matched at a scale in [0.5, 1]; turned off,
  // at 1; a bad count refused.
  for (const auto& t : ev["tests"]) {
    EXPECT_GE(t["query_scale"].get<double>(), 0.5);
    EXPECT_LE(t["query_scale"].get<double>(), 1.0);
  }
  r = run_inspire("eval suggestion --library-data " + (dir / "lib").string() + " --library " + lib.string() +
                  " --samples 1500 --max-queries 2 --per-test --query-scale 0 --json -q");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const auto& t : nlohmann::json::parse(r.out)["tests"]) EXPECT_EQ(t["query_scale"].get<double>(), 1.0);
  EXPECT_TRUE(one_line_error(run_inspire("eval suggestion --library-data " + (dir / "lib").string() + " --library " +
                                         lib.string() + " --query-scale -1 -q")));
  // A library that is not an index of the folder, or no library at all: one clear line.
  fs::create_directories(dir / "other" / "Chair");
  fs::copy_file(query, dir / "other" / "Chair" / "7.off");
  fs::copy_file(dir / "lib" / "Chair" / "7_labels.txt", dir / "other" / "Chair" / "7_labels.txt");
  EXPECT_TRUE(one_line_error(run_inspire("eval suggestion --library-data " + (dir / "other").string() + " --library " +
                                         lib.string() + " -q")));
  EXPECT_NE(run_inspire("eval suggestion --library-data " + (dir / "lib").string() + " --library /nonexistent.inspire -q").code, 0);
}

// Every tunable setting without a code edit: --set changes the pages (max_per_model 1 allows one
// suggestion per model), unknown keys and bad values are refused, --set help lists the keys;
// --results appends a row; the halves of the tuning protocol are reported; --query-data cuts
// the queries from another folder and leaves none of the library out.
TEST(Cli, EvalSetResultsHalvesAndQueryData) {
  const fs::path dir = fs::temp_directory_path() / "inspire_cli_test" / "eval_set";
  fs::remove_all(dir);
  ASSERT_EQ(run_inspire("generate-library --out " + (dir / "lib").string() + " --per-class 2").code, 0);
  const fs::path lib = dir / "lib.inspire";
  ASSERT_EQ(run_inspire("index " + (dir / "lib").string() + " --library " + lib.string() + " --samples 1500 -q").code, 0);
  const std::string base = "eval suggestion --library-data " + (dir / "lib").string() + " --library " + lib.string() +
                           " --samples 1500 --max-queries 4 --per-test --json -q";
  RunResult r = run_inspire(base);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto plain = nlohmann::json::parse(r.out);
  const fs::path csv = dir / "results.csv";
  r = run_inspire(base + " --set max_per_model=1 --set consensus.weight=0 --results " + csv.string());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto one = nlohmann::json::parse(r.out);
  EXPECT_EQ(one["settings"], nlohmann::json({"max_per_model=1", "consensus.weight=0"}));
  int pages_changed = 0;
  for (std::size_t t = 0; t < one["tests"].size(); ++t) {
    std::map<int, int> per_model;
    for (const auto& s : one["tests"][t]["suggestions"]) EXPECT_EQ(++per_model[s["model_rank"].get<int>()], 1);
    pages_changed += one["tests"][t]["suggestions"] != plain["tests"][t]["suggestions"];
  }
  EXPECT_GT(pages_changed, 0);
  // The halves add up to the whole.
  const auto& h = plain["halves"];
  EXPECT_EQ(h["even"]["count"].get<int>() + h["odd"]["count"].get<int>(), plain["count"].get<int>());
  // One header and one row; a second run appends a second row.
  ASSERT_EQ(run_inspire(base + " --results " + csv.string()).code, 0);
  std::ifstream in(csv);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0].rfind("date,commit,eval,", 0), 0u);
  EXPECT_NE(lines[1].find("max_per_model=1;consensus.weight=0"), std::string::npos) << lines[1];
  EXPECT_NE(lines[1].find("hit_at_12"), std::string::npos) << lines[1];
  // Refusals, and the list of keys.
  EXPECT_TRUE(one_line_error(run_inspire(base + " --set no_such_key=1")));
  EXPECT_TRUE(one_line_error(run_inspire(base + " --set claim_power=fast")));
  EXPECT_TRUE(one_line_error(run_inspire(base + " --set claim_power")));
  EXPECT_TRUE(one_line_error(run_inspire(base + " --set analyze.sampling.count=500")));  // fixed by --library
  r = run_inspire("eval suggestion --library-data " + (dir / "lib").string() + " --set help");
  EXPECT_EQ(r.code, 0);
  for (const char* key : {"claim_power", "consensus.weight", "query_scale.models", "correspondence.fit_samples",
                          "analyze.segmentation.merge.threshold"})
    EXPECT_NE(r.out.find(key), std::string::npos) << key;
  for (const char* kind : {"retrieval", "segmentation", "correspondence"}) {
    r = run_inspire(std::string("eval ") + kind + " --library-data " + (dir / "lib").string() + " --set help");
    EXPECT_EQ(r.code, 0) << kind;
    EXPECT_NE(r.out.find("sampling.count"), std::string::npos) << kind;
  }

  // --query-data: the Chair models are the queries, the library the other classes and Chair's
  // first model.
  fs::create_directories(dir / "queries" / "Chair");
  fs::create_directories(dir / "library");
  for (const auto& e : fs::directory_iterator(dir / "lib")) {
    if (!e.is_directory()) continue;
    fs::copy(e.path(), dir / "library" / e.path().filename(), fs::copy_options::recursive);
  }
  int moved = 0;
  for (const auto& e : fs::directory_iterator(dir / "library" / "Chair"))
    if (e.path().extension() == ".off" && moved++ < 1) {
      const fs::path stem = e.path().stem();
      fs::rename(e.path(), dir / "queries" / "Chair" / e.path().filename());
      fs::rename(e.path().parent_path() / (stem.string() + "_labels.txt"), dir / "queries" / "Chair" / (stem.string() + "_labels.txt"));
    }
  ASSERT_EQ(moved, 2);
  r = run_inspire("eval suggestion --library-data " + (dir / "library").string() + " --query-data " +
                  (dir / "queries").string() + " --samples 1000 --per-test --json -q");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto q = nlohmann::json::parse(r.out);
  EXPECT_GT(q["count"].get<int>(), 0);
  for (const auto& t : q["tests"]) EXPECT_NE(t["model"].get<std::string>().find("/queries/"), std::string::npos);
  EXPECT_TRUE(one_line_error(run_inspire("eval suggestion --library-data " + (dir / "library").string() +
                                         " --query-data " + (dir / "library" / "Chair").string() + "/nothing -q")));
}
