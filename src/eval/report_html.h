// `inspire eval ... --report FILE.html`: one self-contained HTML page of an evaluation's JSON
// report (the object `inspire eval <kind> --json` prints), for people rather than scripts.
//
// The page holds, by kind (found from the report's fields, see eval_kind_of):
//   retrieval       nn / ft / st / dcg of D3, raw D3 and D2; per-class bars; the mean 11-point
//                   precision-recall curves of D3 and D2; examples of hits and misses (the
//                   query and its first results, pictured)
//   segmentation    Rand Index errors and part overlap; per-class bars; with --per-model, the
//                   best and worst models pictured with their segments (segmented again here,
//                   default analysis settings)
//   suggestion      hit@4 / hit@12 / novelty@12 / purity; per-class bars; why tests missed;
//                   with --per-test, examples of hits and misses (the model with the part that
//                   was cut from it in red)
//   correspondence  recall, errors, speedup and the time per stage as bars
// and for every kind a table of every top-level figure.
//
// Self-contained: charts are inline SVG, pictures PNG data URIs (render/offscreen_renderer),
// no script, no external resource. Every text from the report (class names, file names,
// messages) is HTML-escaped.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace inspire {

struct ReportHtmlOptions {
  std::string title;          // empty: "Inspire eval <kind>"
  bool pictures = true;       // render example pictures (false: charts and tables only)
  int picture_size = 160;     // pixels, square
  int max_examples = 3;       // hits and misses each (segmentation: best and worst models each)
};

struct ReportHtmlResult {
  std::string html;
  std::string kind;                 // eval_kind_of(report)
  int pictures = 0;                 // pictures embedded
  std::vector<std::string> notes;   // what could not be shown and why (also on the page)
};

// "retrieval", "segmentation", "suggestion", "correspondence", or "" for none of them.
std::string eval_kind_of(const nlohmann::json& report);

// Text made safe for HTML element content and attribute values (& < > " ').
std::string html_escape(const std::string& text);

// The page for `report`. Throws InputError when the report is not a JSON object. Rendering
// problems (no OSMesa, a model file gone) are notes, not errors. Not thread-safe when
// options.pictures is set (one off-screen renderer per call, on the calling thread).
ReportHtmlResult make_report_html(const nlohmann::json& report, const ReportHtmlOptions& options = {});

// make_report_html written to `path`. Throws InputError naming the path when it cannot be
// written.
ReportHtmlResult write_report_html(const nlohmann::json& report, const std::filesystem::path& path,
                                   const ReportHtmlOptions& options = {});

}  // namespace inspire
