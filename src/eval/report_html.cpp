#include "eval/report_html.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>

#include "core/error.h"
#include "eval/labeled_model.h"
#include "io/load_mesh.h"
#include "library/analyze.h"
#include "render/offscreen_renderer.h"
#include "render/palette.h"
#include "render/png_writer.h"
#include "segmentation/segment_mesh.h"

namespace inspire {
namespace fs = std::filesystem;
using json = nlohmann::json;

std::string eval_kind_of(const json& r) {
  if (!r.is_object()) return "";
  if (r.contains("hit_at_4")) return "suggestion";
  if (r.contains("rand_index_error")) return "segmentation";
  if (r.contains("speedup") && r.contains("recall")) return "correspondence";
  if (r.contains("nn") && r.contains("ft") && r.contains("dcg")) return "retrieval";
  return "";
}

std::string html_escape(const std::string& t) {
  std::string o;
  o.reserve(t.size());
  for (char c : t) switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&#39;"; break;
      default: o += c;
    }
  return o;
}

namespace {

std::string fmt(double v, int digits = 3) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

std::string text_of(const json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number_float()) return fmt(v.get<double>(), 4);
  return v.dump();
}

double num(const json& j, const char* key, double fallback = 0) {
  auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : fallback;
}

std::string base64(const std::vector<std::uint8_t>& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < in.size(); i += 3) {
    const std::uint32_t n = (in[i] << 16) | (i + 1 < in.size() ? in[i + 1] << 8 : 0) | (i + 2 < in.size() ? in[i + 2] : 0);
    out += k[(n >> 18) & 63];
    out += k[(n >> 12) & 63];
    out += i + 1 < in.size() ? k[(n >> 6) & 63] : '=';
    out += i + 2 < in.size() ? k[n & 63] : '=';
  }
  return out;
}

// Horizontal bars, one row per (label, value); values in [0, max]. Inline SVG.
std::string bar_chart(const std::string& title, const std::vector<std::pair<std::string, double>>& rows, double max,
                      int digits = 3, const std::string& color = "#3b7dd8") {
  if (rows.empty()) return "";
  const int label_w = 150, bar_w = 360, row_h = 20, top = 26;
  const int h = top + row_h * static_cast<int>(rows.size()) + 8;
  std::ostringstream s;
  s << "<figure class=\"chart\"><svg width=\"" << label_w + bar_w + 70 << "\" height=\"" << h
    << "\" role=\"img\"><title>" << html_escape(title) << "</title>"
    << "<text x=\"0\" y=\"16\" class=\"t\">" << html_escape(title) << "</text>";
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const double v = rows[k].second;
    const double w = max > 0 ? std::clamp(v / max, 0.0, 1.0) * bar_w : 0;
    const int y = top + row_h * static_cast<int>(k);
    s << "<text x=\"" << label_w - 6 << "\" y=\"" << y + 14 << "\" text-anchor=\"end\">" << html_escape(rows[k].first) << "</text>"
      << "<rect x=\"" << label_w << "\" y=\"" << y + 3 << "\" width=\"" << fmt(w, 1) << "\" height=\"" << row_h - 6 << "\" fill=\"" << color
      << "\"/><text x=\"" << label_w + w + 4 << "\" y=\"" << y + 14 << "\">" << fmt(v, digits) << "</text>";
  }
  s << "</svg></figure>\n";
  return s.str();
}

// Lines over x in [0, 1], y in [0, 1] with axes and a legend. Inline SVG.
std::string line_chart(const std::string& title, const std::vector<double>& x,
                       const std::vector<std::pair<std::string, std::vector<double>>>& lines, const std::string& xlabel,
                       const std::string& ylabel) {
  const int W = 420, H = 300, L = 50, B = 40, T = 30, R = 110;
  const double pw = W - L - R, ph = H - T - B;
  static const char* colors[] = {"#3b7dd8", "#d8553b", "#3bae5a", "#8a5bd8"};
  std::ostringstream s;
  s << "<figure class=\"chart\"><svg width=\"" << W << "\" height=\"" << H << "\" role=\"img\"><title>"
    << html_escape(title) << "</title><text x=\"0\" y=\"16\" class=\"t\">" << html_escape(title) << "</text>";
  for (int k = 0; k <= 4; ++k) {
    const double v = k / 4.0;
    const double yy = T + ph * (1 - v), xx = L + pw * v;
    s << "<line x1=\"" << L << "\" y1=\"" << fmt(yy, 1) << "\" x2=\"" << L + pw << "\" y2=\"" << fmt(yy, 1) << "\" stroke=\"#ddd\"/>"
      << "<text x=\"" << L - 6 << "\" y=\"" << fmt(yy + 4, 1) << "\" text-anchor=\"end\">" << fmt(v, 2) << "</text>"
      << "<text x=\"" << fmt(xx, 1) << "\" y=\"" << T + ph + 16 << "\" text-anchor=\"middle\">" << fmt(v, 2) << "</text>";
  }
  s << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << pw << "\" height=\"" << ph << "\" fill=\"none\" stroke=\"#888\"/>"
    << "<text x=\"" << L + pw / 2 << "\" y=\"" << H - 6 << "\" text-anchor=\"middle\">" << html_escape(xlabel) << "</text>"
    << "<text x=\"12\" y=\"" << T + ph / 2 << "\" transform=\"rotate(-90 12 " << T + ph / 2 << ")\" text-anchor=\"middle\">"
    << html_escape(ylabel) << "</text>";
  for (std::size_t l = 0; l < lines.size(); ++l) {
    const auto& ys = lines[l].second;
    std::string pts;
    for (std::size_t k = 0; k < ys.size() && k < x.size(); ++k)
      pts += fmt(L + pw * std::clamp(x[k], 0.0, 1.0), 1) + "," + fmt(T + ph * (1 - std::clamp(ys[k], 0.0, 1.0)), 1) + " ";
    const char* c = colors[l % 4];
    s << "<polyline class=\"curve\" fill=\"none\" stroke=\"" << c << "\" stroke-width=\"2\" points=\"" << pts << "\"/>"
      << "<rect x=\"" << L + pw + 12 << "\" y=\"" << T + 20 * l << "\" width=\"12\" height=\"12\" fill=\"" << c << "\"/>"
      << "<text x=\"" << L + pw + 30 << "\" y=\"" << T + 20 * l + 11 << "\">" << html_escape(lines[l].first) << "</text>";
  }
  s << "</svg></figure>\n";
  return s.str();
}

// Per-class bars of `metric` from report["per_class"], plus the whole set's figure.
std::string per_class_bars(const json& r, const char* metric, const std::string& title, double max = 1) {
  auto pc = r.find("per_class");
  if (pc == r.end() || !pc->is_object()) return "";
  std::vector<std::pair<std::string, double>> rows;
  for (const auto& [cls, v] : pc->items())
    if (v.is_object() && v.contains(metric) && v[metric].is_number()) rows.emplace_back(cls, v[metric].get<double>());
  if (r.contains(metric) && r[metric].is_number()) rows.emplace_back("all", r[metric].get<double>());
  return bar_chart(title, rows, max);
}

// Every top-level figure (numbers, strings, booleans; objects as their flat numbers).
std::string figures_table(const json& r) {
  std::ostringstream s;
  s << "<table class=\"figures\"><tr><th>figure</th><th>value</th></tr>\n";
  for (const auto& [k, v] : r.items()) {
    if (v.is_primitive()) {
      s << "<tr><td>" << html_escape(k) << "</td><td>" << html_escape(text_of(v)) << "</td></tr>\n";
    } else if (v.is_object() && k != "per_class") {
      std::string flat;
      for (const auto& [k2, v2] : v.items())
        if (v2.is_primitive()) flat += (flat.empty() ? "" : ", ") + k2 + " " + text_of(v2);
      if (!flat.empty()) s << "<tr><td>" << html_escape(k) << "</td><td>" << html_escape(flat) << "</td></tr>\n";
    }
  }
  s << "</table>\n";
  return s.str();
}

// Pictures of models through one renderer; a model that cannot be read or drawn is a note.
struct Pictures {
  const ReportHtmlOptions& o;
  ReportHtmlResult& res;
  std::unique_ptr<OffscreenRenderer> renderer;
  bool failed = false;

  // A data-URI <img> of the mesh file (faces `red` in red, the rest grey or faint), or "".
  std::string model(const std::string& path, const std::vector<int>& red = {}, const std::vector<int>* segments = nullptr,
                    const Vec3& color = Vec3(0.7f, 0.7f, 0.7f)) {
    if (!o.pictures || failed) return "";
    try {
      if (!renderer) renderer = std::make_unique<OffscreenRenderer>();
      LoadMeshResult lr = load_mesh(path);
      return image(lr.mesh, lr.up_axis, red, segments, color);
    } catch (const RenderError& e) {
      failed = true;
      res.notes.push_back(std::string("no pictures: ") + e.what());
    } catch (const InputError& e) {
      res.notes.push_back(std::string("no picture of a model: ") + e.what());
    }
    return "";
  }
  std::string image(const Mesh& m, int up_axis, const std::vector<int>& red, const std::vector<int>* segments, const Vec3& color) {
    RenderOptions ro;
    ro.width = ro.height = o.picture_size;
    ro.views = {default_views().front()};
    ro.up_axis = up_axis >= 0 ? up_axis : 1;
    std::vector<RenderItem> items(1);
    items[0].mesh = &m;
    items[0].color = color;
    if (segments) items[0].face_colors = face_colors_from_labels(*segments);
    if (!red.empty()) {
      RenderItem part;
      part.mesh = &m;
      part.faces = red;
      part.color = Vec3(0.9f, 0.2f, 0.15f);
      items[0].alpha = 0.2f;
      items.insert(items.begin(), part);
    }
    const std::vector<std::uint8_t> png = encode_png(renderer->render(items, ro));
    ++res.pictures;
    return "<img alt=\"\" width=\"" + std::to_string(o.picture_size) + "\" height=\"" + std::to_string(o.picture_size) +
           "\" src=\"data:image/png;base64," + base64(png) + "\">";
  }
};

std::string figure(const std::string& img, const std::string& caption, const std::string& cls = "") {
  return "<figure class=\"pic " + cls + "\">" + img + "<figcaption>" + html_escape(caption) + "</figcaption></figure>";
}

std::string file_name(const json& path) { return path.is_string() ? fs::path(path.get<std::string>()).filename().string() : ""; }

// ---- the kinds

std::string retrieval_body(const json& r, Pictures& pics, const ReportHtmlOptions& o) {
  std::ostringstream s;
  std::vector<std::pair<std::string, double>> overall;
  for (const char* m : {"nn", "ft", "st", "dcg"}) overall.emplace_back(std::string("D3 ") + m, num(r, m));
  for (const char* which : {"d3_raw", "d2"})
    if (r.contains(which) && r[which].is_object())
      for (const char* m : {"nn", "ft", "st", "dcg"}) overall.emplace_back(std::string(which == std::string("d2") ? "D2 " : "raw D3 ") + m, num(r[which], m));
  s << "<h2>Retrieval quality</h2><p>Nearest neighbour (nn), first and second tier (ft, st) and discounted cumulative "
       "gain (dcg) over " << num(r, "count") << " queries; D3 as searched (re-ranked unless --no-rerank), the paper's raw D3 "
       "ranking and the D2 baseline.</p>"
    << bar_chart("nn / ft / st / dcg", overall, 1);
  s << "<h2>Per class (D3)</h2>" << per_class_bars(r, "nn", "nearest neighbour by class") << per_class_bars(r, "ft", "first tier by class")
    << per_class_bars(r, "dcg", "dcg by class");
  if (auto pr = r.find("precision_recall"); pr != r.end() && pr->is_object() && (*pr)["recall"].is_array()) {
    const auto x = (*pr)["recall"].get<std::vector<double>>();
    std::vector<std::pair<std::string, std::vector<double>>> lines;
    if ((*pr)["d3"].is_array() && !(*pr)["d3"].empty()) lines.emplace_back("D3", (*pr)["d3"].get<std::vector<double>>());
    if ((*pr)["d2"].is_array() && !(*pr)["d2"].empty()) lines.emplace_back("D2", (*pr)["d2"].get<std::vector<double>>());
    s << "<h2>Precision and recall</h2><p>Mean interpolated precision at 11 recall levels over the queries.</p>"
      << line_chart("precision-recall", x, lines, "recall", "precision");
  }
  if (auto ex = r.find("examples"); ex != r.end() && ex->is_array() && !ex->empty()) {
    for (bool hit : {true, false}) {
      int shown = 0;
      std::string rows;
      for (const auto& e : *ex) {
        if (!e.is_object() || e.value("hit", false) != hit || shown >= o.max_examples) continue;
        ++shown;
        const std::string cls = e.value("class", "");
        rows += "<div class=\"example\">" + figure(pics.model(e.value("query", ""), {}, nullptr, Vec3(0.2f, 0.75f, 0.3f)),
                                                  "query: " + cls + " " + file_name(e["query"]), "query");
        int k = 0;
        for (const auto& t : e.value("top", json::array())) {
          if (++k > 3) break;
          const bool same = t.value("class", "") == cls;
          rows += figure(pics.model(t.value("path", ""), {}, nullptr, same ? Vec3(0.25f, 0.45f, 0.95f) : Vec3(0.6f, 0.6f, 0.6f)),
                         "#" + std::to_string(k) + " " + t.value("class", "") + " " + file_name(t["path"]), same ? "right" : "wrong");
        }
        rows += "</div>\n";
      }
      s << "<h2>" << (hit ? "Hits" : "Misses") << ": the first result is " << (hit ? "" : "not ") << "of the query's class</h2>"
        << (rows.empty() ? "<p>None.</p>" : rows);
    }
  }
  return s.str();
}

std::string segmentation_body(const json& r, Pictures& pics, const ReportHtmlOptions& o, ReportHtmlResult& res) {
  std::ostringstream s;
  s << "<h2>Segmentation quality</h2><p>Rand Index error against every human segmentation and against the part labels "
       "(lower is better), and the part overlap with the label pieces (higher is better), over " << num(r, "count") << " models.</p>"
    << bar_chart("overall", {{"RI error", num(r, "rand_index_error")}, {"RI error, labels", num(r, "rand_index_error_labels")},
                             {"part IoU", num(r, "part_iou_labels")}, {"part recall", num(r, "part_recall_labels")},
                             {"parts merged", num(r, "part_merged_labels")}, {"parts split", num(r, "part_split_labels")}}, 1)
    << "<h2>Per class</h2>" << per_class_bars(r, "rand_index_error", "Rand Index error by class", 0.5)
    << per_class_bars(r, "part_recall_labels", "part recall by class");
  auto models = r.find("models");
  if (models == r.end() || !models->is_array() || models->empty()) {
    res.notes.push_back("no example pictures: run with --per-model for them");
    return s.str();
  }
  std::vector<const json*> ms;
  for (const auto& m : *models)
    if (m.is_object() && m.contains("rand_index_error")) ms.push_back(&m);
  std::sort(ms.begin(), ms.end(), [](const json* a, const json* b) { return num(*a, "rand_index_error") < num(*b, "rand_index_error"); });
  for (bool best : {true, false}) {
    s << "<h2>" << (best ? "Best" : "Worst") << " segmented models</h2><div class=\"example\">";
    for (int k = 0; k < o.max_examples && k < static_cast<int>(ms.size()); ++k) {
      const json& m = *ms[best ? static_cast<std::size_t>(k) : ms.size() - 1 - static_cast<std::size_t>(k)];
      std::string img;
      if (o.pictures && !pics.failed) {
        try {
          LoadMeshResult lr = load_mesh(m.value("path", ""));
          const AnalyzeOptions ao;
          const ShapeAnalysis a = analyze_mesh(lr.mesh, ao);
          const SegmentationResult seg = segment_mesh(a.mesh, a.samples, ao.segmentation);
          if (!pics.renderer) pics.renderer = std::make_unique<OffscreenRenderer>();
          img = pics.image(lr.mesh, lr.up_axis, {}, &seg.face_segment, Vec3(0.7f, 0.7f, 0.7f));
        } catch (const RenderError& e) {
          pics.failed = true;
          res.notes.push_back(std::string("no pictures: ") + e.what());
        } catch (const InputError& e) {
          res.notes.push_back(std::string("no picture of a model: ") + e.what());
        }
      }
      s << figure(img, m.value("class", "") + " " + file_name(m["path"]) + ": RI error " + fmt(num(m, "rand_index_error")) + ", " +
                           std::to_string(static_cast<int>(num(m, "segments"))) + " segments");
    }
    s << "</div>\n";
  }
  return s.str();
}

std::string suggestion_body(const json& r, Pictures& pics, const ReportHtmlOptions& o, ReportHtmlResult& res) {
  std::ostringstream s;
  s << "<h2>Part completion</h2><p>A labeled part is cut from a model; a test is a hit at 4 (12) when among the first 4 "
       "(12) suggestions is a segment of another model of the same class whose faces mostly carry the cut part's label. "
    << num(r, "count") << " tests.</p>"
    << bar_chart("overall", {{"hit@4", num(r, "hit_at_4")}, {"hit@12", num(r, "hit_at_12")}, {"novelty@12", num(r, "novelty_at_12")},
                             {"purity", num(r, "purity")}}, 1)
    << "<h2>Per class</h2>" << per_class_bars(r, "hit_at_4", "hit@4 by class") << per_class_bars(r, "hit_at_12", "hit@12 by class");
  if (auto mi = r.find("misses"); mi != r.end() && mi->is_object() && !mi->empty()) {
    std::vector<std::pair<std::string, double>> rows;
    double most = 0;
    for (const auto& [why, n] : mi->items())
      if (n.is_number()) rows.emplace_back(why, n.get<double>()), most = std::max(most, n.get<double>());
    s << "<h2>Why tests missed</h2><p>One reason per test missed at 12. retrieval: no model of the query's class gave "
         "suggestions; segmentation: those models have no segment whose faces mostly carry the cut label; threshold: one "
         "has such a segment, but it was not offered; ranking: it was offered, below rank 12.</p>"
      << bar_chart("misses by reason (tests)", rows, most, 0, "#d8553b");
  }
  auto tests = r.find("tests");
  if (tests == r.end() || !tests->is_array() || tests->empty()) {
    res.notes.push_back("no example pictures: run with --per-test for them");
    return s.str();
  }
  for (bool hit : {true, false}) {
    s << "<h2>" << (hit ? "Hits" : "Misses") << "</h2><p>The model each test cut, the cut part in red.</p><div class=\"example\">";
    int shown = 0;
    for (const auto& t : *tests) {
      if (!t.is_object() || shown >= o.max_examples) continue;
      const int rank = static_cast<int>(num(t, "hit_rank"));
      const bool is_hit = rank > 0 && rank <= 12;
      if (is_hit != hit) continue;
      ++shown;
      const std::string path = t.value("model", ""), label = t.value("label", "");
      std::vector<int> cut;
      std::string img;
      if (o.pictures && !pics.failed) {
        try {
          const LoadMeshResult lr = load_mesh(path);
          const FaceLabels fl = read_face_labels(labels_path_for(path), lr.mesh.num_faces());
          for (int f = 0; f < lr.mesh.num_faces(); ++f)
            if (fl.names[static_cast<std::size_t>(fl.face_label[static_cast<std::size_t>(f)])] == label) cut.push_back(f);
          if (!pics.renderer) pics.renderer = std::make_unique<OffscreenRenderer>();
          img = pics.image(lr.mesh, lr.up_axis, cut, nullptr, Vec3(0.7f, 0.7f, 0.7f));
        } catch (const RenderError& e) {
          pics.failed = true;
          res.notes.push_back(std::string("no pictures: ") + e.what());
        } catch (const InputError& e) {
          res.notes.push_back(std::string("no picture of a test: ") + e.what());
        }
      }
      const std::string miss = t.value("miss", "");
      s << figure(img, t.value("class", "") + " " + file_name(t["model"]) + " without its " + label + ": " +
                           (hit ? "hit at rank " + std::to_string(rank) : "missed (" + (miss.empty() ? "ranking" : miss) + ")"),
                  hit ? "right" : "wrong");
    }
    s << "</div>\n";
  }
  return s.str();
}

std::string correspondence_body(const json& r) {
  std::ostringstream s;
  s << "<h2>Approximate correspondence</h2><p>Recall of the exact nearest neighbours and the speedup over exact all-pairs "
       "search, " << num(r, "count") << " pairs.</p>"
    << bar_chart("recall", {{"recall", num(r, "recall")}, {"min recall", num(r, "min_recall")},
                            {"orientation agreement", num(r, "orientation_agreement")}}, 1);
  std::vector<std::pair<std::string, double>> ms;
  double most = 0;
  for (const char* k : {"ms_per_pair", "exact_ms_per_pair", "build_ms", "signature_ms", "project_ms", "scan_ms", "rerank_ms", "decode_ms"})
    if (r.contains(k) && r[k].is_number()) ms.emplace_back(k, r[k].get<double>()), most = std::max(most, r[k].get<double>());
  s << bar_chart("time (ms)", ms, most, 1, "#8a5bd8")
    << bar_chart("speedup over exact", {{"speedup", num(r, "speedup")}}, std::max(1.0, num(r, "speedup")), 1, "#3bae5a");
  return s.str();
}

const char* kStyle =
    "body{font:14px/1.4 system-ui,sans-serif;margin:24px;color:#222;max-width:1100px}h1{font-size:22px}h2{font-size:17px;"
    "margin-top:28px}svg text{font:12px system-ui,sans-serif;fill:#222}svg text.t{font-weight:600}figure{margin:0}"
    ".chart{display:inline-block;margin:6px 18px 6px 0;vertical-align:top}.example{display:flex;flex-wrap:wrap;gap:10px;"
    "margin:8px 0}.pic{width:170px;font-size:12px}.pic img{border:1px solid #ccc;display:block}.pic.right figcaption{color:"
    "#1d5fbf}.pic.wrong figcaption{color:#b33}table.figures{border-collapse:collapse;margin-top:8px}table.figures td,"
    "table.figures th{border:1px solid #ddd;padding:3px 8px;text-align:left}.notes{color:#a55}";

}  // namespace

ReportHtmlResult make_report_html(const json& report, const ReportHtmlOptions& o) {
  if (!report.is_object()) throw InputError("an eval report must be a JSON object");
  ReportHtmlResult res;
  res.kind = eval_kind_of(report);
  Pictures pics{o, res, nullptr, false};
  std::string body;
  if (res.kind == "retrieval") body = retrieval_body(report, pics, o);
  else if (res.kind == "segmentation") body = segmentation_body(report, pics, o, res);
  else if (res.kind == "suggestion") body = suggestion_body(report, pics, o, res);
  else if (res.kind == "correspondence") body = correspondence_body(report);
  else res.notes.push_back("not a report of a known eval kind: only its figures are shown");
  const std::string title = o.title.empty() ? "Inspire eval " + (res.kind.empty() ? std::string("report") : res.kind) : o.title;
  std::ostringstream s;
  s << "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" << html_escape(title)
    << "</title><meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; style-src 'unsafe-inline'\">"
    << "<style>" << kStyle << "</style></head>\n<body data-kind=\"" << html_escape(res.kind) << "\"><h1>" << html_escape(title) << "</h1>\n";
  if (!res.notes.empty()) {
    s << "<ul class=\"notes\">";
    for (const auto& n : res.notes) s << "<li>" << html_escape(n) << "</li>";
    s << "</ul>\n";
  }
  s << body << "<h2>All figures</h2>" << figures_table(report) << "</body></html>\n";
  res.html = s.str();
  return res;
}

ReportHtmlResult write_report_html(const json& report, const fs::path& path, const ReportHtmlOptions& o) {
  ReportHtmlResult res = make_report_html(report, o);
  std::ofstream f(path, std::ios::binary);
  f << res.html;
  if (!f) throw InputError("cannot write the report " + path.string());
  return res;
}

}  // namespace inspire
