// eval/report_html: one self-contained page per eval kind, text escaped, pictures embedded.
#include "eval/report_html.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace inspire;
using json = nlohmann::json;

namespace {

int count(const std::string& s, const std::string& part) {
  int n = 0;
  for (std::size_t p = s.find(part); p != std::string::npos; p = s.find(part, p + 1)) ++n;
  return n;
}

// A box as an OBJ file, for the example pictures.
std::string box_obj(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("report-html-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const Mesh m = test::make_box(Vec3(0, 0, 0), Vec3(1, 2, 0.5f));
  const fs::path p = dir / name;
  std::ofstream o(p);
  for (int i = 0; i < m.num_vertices(); ++i) o << "v " << m.V(i, 0) << " " << m.V(i, 1) << " " << m.V(i, 2) << "\n";
  for (int f = 0; f < m.num_faces(); ++f) o << "f " << m.F(f, 0) + 1 << " " << m.F(f, 1) + 1 << " " << m.F(f, 2) + 1 << "\n";
  return p.string();
}

// No script, no resource from elsewhere: nothing but data: URIs.
void expect_self_contained(const std::string& html) {
  EXPECT_EQ(count(html, "<script"), 0);
  EXPECT_EQ(count(html, "http://") + count(html, "https://") + count(html, "src=\"/") + count(html, "href="), 0);
}

}  // namespace

TEST(ReportHtml, KindFromTheFields) {
  EXPECT_EQ(eval_kind_of(json{{"nn", 1}, {"ft", 1}, {"dcg", 1}}), "retrieval");
  EXPECT_EQ(eval_kind_of(json{{"rand_index_error", 0.1}}), "segmentation");
  EXPECT_EQ(eval_kind_of(json{{"hit_at_4", 0.5}}), "suggestion");
  EXPECT_EQ(eval_kind_of(json{{"recall", 0.9}, {"speedup", 9}}), "correspondence");
  EXPECT_EQ(eval_kind_of(json{{"x", 1}}), "");
  EXPECT_EQ(html_escape("<a href='x'>&\"</a>"), "&lt;a href=&#39;x&#39;&gt;&amp;&quot;&lt;/a&gt;");
}

TEST(ReportHtml, RetrievalPageHasBarsCurveAndPicturesWithEveryNameEscaped) {
  const std::string bad = "<img src=x onerror=alert(1)>";
  const std::string q = box_obj("q.obj"), hit = box_obj("hit.obj");
  json r = {{"nn", 0.5},
            {"ft", 0.4},
            {"st", 0.6},
            {"dcg", 0.7},
            {"count", 2},
            {"d2", {{"nn", 0.25}, {"ft", 0.2}, {"st", 0.3}, {"dcg", 0.5}}},
            {"per_class", {{bad, {{"nn", 1.0}, {"ft", 0.5}, {"dcg", 0.8}}}, {"Chair", {{"nn", 0.0}, {"ft", 0.3}, {"dcg", 0.6}}}}},
            {"precision_recall", {{"recall", {0.0, 0.5, 1.0}}, {"d3", {1.0, 0.8, 0.4}}, {"d2", {0.7, 0.5, 0.2}}}},
            {"examples", json::array({{{"query", q}, {"class", bad}, {"hit", true}, {"top", {{{"path", hit}, {"class", bad}}}}},
                                      {{"query", q}, {"class", "Chair"}, {"hit", false}, {"top", {{{"path", hit}, {"class", bad}}}}}})}};
  const ReportHtmlResult res = make_report_html(r);
  EXPECT_EQ(res.kind, "retrieval");
  EXPECT_EQ(count(res.html, bad), 0) << "markup from the report reached the page";
  EXPECT_GT(count(res.html, "&lt;img src=x onerror=alert(1)&gt;"), 2);
  EXPECT_GE(count(res.html, "<svg"), 4);               // overall, three per-class charts, the curve
  EXPECT_EQ(count(res.html, "<polyline class=\"curve\""), 2);  // D3 and D2
  expect_self_contained(res.html);
  if (res.notes.empty()) {  // OSMesa is there: the query and its first result of each example
    EXPECT_EQ(res.pictures, 4);
    EXPECT_EQ(count(res.html, "src=\"data:image/png;base64,"), 4);
  }
  // Without pictures: charts only.
  ReportHtmlOptions no;
  no.pictures = false;
  EXPECT_EQ(make_report_html(r, no).pictures, 0);
}

TEST(ReportHtml, SuggestionPageShowsMissReasonsAndSaysWhatIsMissing) {
  const json r = {{"hit_at_4", 0.5}, {"hit_at_12", 0.75}, {"novelty_at_12", 0.8}, {"purity", 0.9}, {"count", 4},
                  {"misses", {{"ranking", 1}, {"segmentation", 2}}}, {"per_class", {{"Airplane", {{"hit_at_4", 0.5}, {"hit_at_12", 1.0}}}}}};
  const ReportHtmlResult res = make_report_html(r);
  EXPECT_EQ(res.kind, "suggestion");
  EXPECT_NE(res.html.find("misses by reason"), std::string::npos);
  EXPECT_NE(res.html.find(">segmentation<"), std::string::npos);
  ASSERT_EQ(res.notes.size(), 1u);  // no --per-test: no examples, and the page says so
  EXPECT_NE(res.notes[0].find("--per-test"), std::string::npos);
  EXPECT_NE(res.html.find("--per-test"), std::string::npos);
  expect_self_contained(res.html);
}

TEST(ReportHtml, WritesTheFileOrSaysWhyNot) {
  const fs::path out = fs::temp_directory_path() / ("report-html-test-" + std::to_string(::getpid()) + ".html");
  const auto res = write_report_html(json{{"recall", 0.9}, {"speedup", 9.0}, {"ms_per_pair", 2.0}}, out);
  EXPECT_EQ(res.kind, "correspondence");
  std::ifstream f(out);
  const std::string text((std::istreambuf_iterator<char>(f)), {});
  EXPECT_EQ(text, res.html);
  fs::remove(out);
  EXPECT_THROW(write_report_html(json{{"nn", 1}}, "/nonexistent-dir/x.html"), InputError);
  EXPECT_THROW(make_report_html(json::array()), InputError);
}
