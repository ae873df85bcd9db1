// inspire eval retrieval|segmentation|suggestion|correspondence
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <ctime>
#include <fstream>
#include <functional>
#include <iostream>
#include <memory>
#include <optional>

#include "cli/subcommands.h"
#include "core/error.h"
#include "core/printable.h"
#include "core/progress.h"
#include "core/tunables.h"
#include "eval/eval_tunables.h"
#include "inspire_commit.h"
#include "eval/completion_eval.h"
#include "eval/correspondence_eval.h"
#include "eval/report_html.h"
#include "eval/retrieval_eval.h"
#include "eval/segmentation_eval.h"
#include "eval/suggestion_eval.h"
#include "suggest/query_scale.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

// The flags of one `eval` subcommand (each has its own).
struct EvalArgs {
  std::string library_data, query_data;
  int max_queries = 0;
  int threads = 0;
  int samples = 3000;
  bool json = false;
  bool quiet = false;
  bool no_rerank = false;  // retrieval
  bool per_model = false;  // segmentation
  int models_per_query = CorrespondenceEvalOptions{}.models_per_query;  // correspondence
  std::string library;     // suggestion: an indexed library of the folder
  bool per_test = false;   // suggestion
  std::string report;      // --report FILE.html (eval/report_html.h)
  std::vector<std::string> sets;  // --set key=value (eval/eval_tunables.h), in order
  std::string results;     // --results FILE.csv: append one row for this run
  std::string kind;        // the eval's name
  int query_scale = QueryScaleOptions{}.models;  // suggestion: SuggestOptions::query_scale.models (0: off)
  std::vector<std::string> distractors;  // suggestion, completion: folders of further library models
  bool keep_model = false;  // completion: the cut model stays in the library
};

void print(const nlohmann::json& j, bool as_json) {
  if (as_json) {
    std::cout << json_text(j, 2) << "\n";
    return;
  }
  for (const auto& [k, v] : j.items())
    if (!v.is_object()) std::cout << k << ": " << json_text(v) << "\n";
  for (const auto& [k, v] : j.items())
    if (v.is_object()) std::cout << k << ": " << json_text(v) << "\n";
}

// `--set help` was given: the keys were printed, nothing is run.
struct SetHelpShown {};

// Applies the run's --set assignments to the options bound in `t` (help: prints the keys and
// stops the run). Returns them as the report's "settings".
nlohmann::json apply_sets(Tunables& t, const EvalArgs& a) {
  for (const std::string& s : a.sets)
    if (s == "help") {
      std::cout << "settings of `inspire eval " << a.kind << "` (--set key=value; default in parentheses):\n" << t.help();
      throw SetHelpShown{};
    }
  t.set_all(a.sets);
  return a.sets;
}

// The CSV field of `text`: quoted, inner quotes doubled.
std::string csv_field(const std::string& text) {
  std::string out = "\"";
  for (char c : text) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

// Appends one row for this run to the results table (header first when the file is new):
// date, commit, eval, data, settings, and the report's top-level figures as compact JSON.
void append_results_row(const EvalArgs& a, const nlohmann::json& report) {
  nlohmann::json figures = nlohmann::json::object();
  for (const auto& [k, v] : report.items())
    if (v.is_number() || v.is_boolean() || (k == "halves" || k == "d2" || k == "d3_raw")) figures[k] = v;
  std::error_code ec;
  const bool fresh = !fs::exists(a.results, ec) || fs::file_size(a.results, ec) == 0;
  std::ofstream out(a.results, std::ios::app);
  if (!out) throw InputError(a.results + ": cannot append the results row");
  if (fresh) out << "date,commit,eval,library_data,query_data,max_queries,settings,figures\n";
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char date[32];
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  std::string settings;
  for (const std::string& s : a.sets) settings += (settings.empty() ? "" : ";") + s;
  out << date << "," << INSPIRE_COMMIT << "," << a.kind << "," << csv_field(a.library_data) << ","
      << csv_field(a.query_data) << "," << a.max_queries << "," << csv_field(settings) << "," << csv_field(json_text(figures))
      << "\n";
}

// A progress bar whose total is known only once the work has started.
struct LazyBar {
  bool quiet;
  std::unique_ptr<ProgressBar> bar;
  ProgressFn fn() {
    return [this](std::size_t d, std::size_t t) {
      if (!bar || t != total) {
        if (bar) bar->finish();
        bar = std::make_unique<ProgressBar>(t > total && total > 0 ? "querying" : "analyzing", t, !quiet);
        total = t;
      }
      bar->set(d);
    };
  }
  std::size_t total = 0;
  ~LazyBar() {
    if (bar) bar->finish();
  }
};

// One evaluation: what it reports, as JSON, given the flags and a progress callback.
using EvalFn = std::function<nlohmann::json(const EvalArgs&, const ProgressFn&)>;

// Runs `evaluate` under a progress bar (finished before anything is printed), then prints its
// report as JSON or as a table. Errors propagate as exceptions (InputError: exit 1).
int run_eval(const EvalArgs& a, const EvalFn& evaluate) {
  nlohmann::json report;
  try {
    LazyBar bar{a.quiet, nullptr};
    report = evaluate(a, bar.fn());
  } catch (const SetHelpShown&) {
    return 0;
  }
  if (!a.report.empty()) write_report_html(report, a.report);
  if (!a.results.empty()) append_results_row(a, report);
  print(report, a.json);
  return 0;
}

// The flags every evaluation that analyzes models takes.
template <class Options>
Options analyze_options(const EvalArgs& a) {
  Options o;
  o.max_queries = a.max_queries;
  o.threads = a.threads;
  o.analyze.sampling.count = a.samples;
  return o;
}

nlohmann::json eval_retrieval(const EvalArgs& a, const ProgressFn& progress) {
  auto o = analyze_options<RetrievalEvalOptions>(a);
  o.rerank = !a.no_rerank;
  Tunables t;
  add_tunables(t, o.analyze, "analyze.");
  add_tunables(t, o.rerank_options, "rerank.");
  const nlohmann::json settings = apply_sets(t, a);
  std::optional<fs::path> q;
  if (!a.query_data.empty()) q = a.query_data;
  nlohmann::json j = to_json(evaluate_retrieval(a.library_data, q, o, progress));
  j["settings"] = settings;
  return j;
}

// Rand Index error against the human segmentations and the part labels (BRIEF.md), and the part
// overlap with the label pieces (eval/part_overlap.h);
// --per-model also lists every model.
nlohmann::json eval_segmentation(const EvalArgs& a, const ProgressFn& progress) {
  if (!a.query_data.empty()) throw InputError("eval segmentation: --query-data does not apply (each model is measured on its own)");
  auto o = analyze_options<SegmentationEvalOptions>(a);
  Tunables t;
  add_tunables(t, o.analyze, "analyze.");
  const nlohmann::json settings = apply_sets(t, a);
  nlohmann::json j = to_json(evaluate_segmentation(a.library_data, o, progress), a.per_model);
  j["settings"] = settings;
  return j;
}

// --library measures an indexed library of the folder instead of analyzing it again;
// --per-test lists every test's page.
nlohmann::json eval_suggestion(const EvalArgs& a, const ProgressFn& progress) {
  auto o = analyze_options<SuggestionEvalOptions>(a);
  o.library = a.library;
  o.per_test = a.per_test;
  o.query_dir = a.query_data;
  for (const std::string& d : a.distractors) o.distractors.emplace_back(d);
  o.suggest.tuning.query_scale.models = a.query_scale;
  Tunables t;
  add_tunables(t, o.suggest);
  add_tunables(t, o.analyze, "analyze.");
  const nlohmann::json settings = apply_sets(t, a);
  if (!a.library.empty())
    for (const std::string& s : a.sets)
      if (s.rfind("analyze.", 0) == 0)
        throw InputError("eval suggestion: --set " + s + " changes the analysis, which a stored --library fixes; leave out --library");
  nlohmann::json j = to_json(evaluate_suggestions(a.library_data, o, progress));
  j["settings"] = settings;
  return j;
}

// Label-free part completion (eval/completion_eval.h); --library as for suggestion, indexed
// from the folder and the distractors.
nlohmann::json eval_completion(const EvalArgs& a, const ProgressFn& progress) {
  auto o = analyze_options<CompletionEvalOptions>(a);
  o.library = a.library;
  o.per_test = a.per_test;
  o.keep_model = a.keep_model;
  for (const std::string& d : a.distractors) o.distractors.emplace_back(d);
  if (!a.query_data.empty()) throw InputError("eval completion: --query-data does not apply (use --distractors for more library models)");
  Tunables t;
  add_tunables(t, o.suggest);
  add_tunables(t, o.analyze, "analyze.");
  t.add("completion.seed", &o.seed, "order in which the folder's models give their tests");
  t.add("completion.min_part_share", &o.min_part_share, "parts covering less of the model's area are not tested");
  t.add("completion.max_shell_share", &o.max_shell_share, "shell groups covering more are not tested");
  t.add("completion.max_parts_per_model", &o.max_parts_per_model, "parts tested per model (a seeded choice)");
  t.add("completion.fill_distance", &o.fill_distance, "fill distance, share of the model's diagonal");
  const nlohmann::json settings = apply_sets(t, a);
  nlohmann::json j = to_json(evaluate_completion(a.library_data, o, progress));
  j["settings"] = settings;
  return j;
}

nlohmann::json eval_correspondence(const EvalArgs& a, const ProgressFn& progress) {
  CorrespondenceEvalOptions o;
  if (a.max_queries > 0) o.max_queries = a.max_queries;
  o.models_per_query = a.models_per_query;
  o.threads = a.threads;
  o.sampling.count = a.samples;
  if (!a.query_data.empty()) o.query_dir = a.query_data;
  Tunables t;
  add_tunables(t, o);
  const nlohmann::json settings = apply_sets(t, a);
  nlohmann::json j = to_json(evaluate_correspondence(a.library_data, o, progress));
  j["settings"] = settings;
  return j;
}

// Adds `eval <name>` with the flags every evaluation takes; when it is chosen, the action runs
// `evaluate` on its flags. The caller adds the subcommand's own flags to `args`.
CLI::App* add_eval(CLI::App* eval, Action& action, const std::string& name, const std::string& about,
                   const std::shared_ptr<EvalArgs>& args, EvalFn evaluate) {
  CLI::App* s = eval->add_subcommand(name, about);
  EvalArgs& a = *args;
  s->add_option("--library-data", a.library_data, "Folder with one sub-folder of models per class")
      ->required()
      ->check(CLI::ExistingDirectory);
  s->add_option("--query-data", a.query_data, "Separate folder of query models (default: leave-one-out)")
      ->check(CLI::ExistingDirectory);
  s->add_option("--max-queries", a.max_queries, "Score only this many queries (reproducible subset)")
      ->check(CLI::NonNegativeNumber);
  s->add_option("--threads,-j", a.threads, "Worker threads (default: all cores)")->check(CLI::NonNegativeNumber);
  s->add_option("--samples", a.samples, "Surface samples per model (paper: 3000)")->check(CLI::Range(100, 100000));
  s->add_flag("--json", a.json, "Print one JSON object");
  s->add_flag("--quiet,-q", a.quiet, "No progress bar");
  s->add_option("--report", a.report, "Also write the figures as one self-contained HTML page (charts, example pictures)");
  s->add_option("--set", a.sets, "Change a setting, key=value (repeatable; `--set help` lists every key with its default)")
      ->allow_extra_args(false);
  s->add_option("--results", a.results, "Append one row for this run to this CSV table (docs/experiments/results.csv)");
  a.kind = name;
  s->callback([&action, args, evaluate = std::move(evaluate)] {
    action = [args, evaluate] { return run_eval(*args, evaluate); };
  });
  return s;
}

}  // namespace

void register_eval_commands(CLI::App& app, Action& action) {
  CLI::App* eval = app.add_subcommand("eval", "Measure quality and speed on a labeled model folder");
  eval->require_subcommand(1);
  auto ra = std::make_shared<EvalArgs>();
  add_eval(eval, action, "retrieval", "Retrieval: nn, ft, st, dcg of D3 beside the D2 baseline", ra, eval_retrieval)
      ->add_flag("--no-rerank", ra->no_rerank, "Score D3 by raw similarity only (paper), without the neighbourhood re-ranking");

  auto ga = std::make_shared<EvalArgs>();
  add_eval(eval, action, "segmentation", "Segmentation: Rand Index error against human segmentations and labels, part overlap with the label pieces", ga,
           eval_segmentation)
      ->add_flag("--per-model", ga->per_model, "Also list every model's figures");

  auto sa = std::make_shared<EvalArgs>();
  CLI::App* sug = add_eval(eval, action, "suggestion", "Part completion: hit@4, hit@12, novelty@12, purity", sa, eval_suggestion);
  sug->add_option("--library", sa->library,
                  "Use this library, indexed from the same folder (`inspire index`), instead of analyzing the folder again")
      ->check(CLI::ExistingFile);
  sug->add_flag("--per-test", sa->per_test, "Also list every test: its page of suggestions and why it missed");
  sug->add_option("--distractors", sa->distractors,
                  "Folders of unlabeled library models (never queried; distractor_share of the first 12)")
      ->check(CLI::ExistingDirectory);
  sug->add_option("--query-scale", sa->query_scale,
                  "Estimate each query's scale from its matches on the first N models and match it at that scale "
                  "(0: off; default 5)")
      ->check(CLI::Range(0, 60));

  auto pa = std::make_shared<EvalArgs>();
  CLI::App* comp = add_eval(eval, action, "completion",
                            "Label-free part completion: cut a part or shell group, place the suggestions, fill@4, fill@12",
                            pa, eval_completion);
  comp->add_option("--distractors", pa->distractors, "Folders of further library models (never cut; repeatable)")
      ->check(CLI::ExistingDirectory);
  comp->add_option("--library", pa->library,
                   "Use this library, indexed from the folder and the distractors, instead of analyzing them")
      ->check(CLI::ExistingFile);
  comp->add_flag("--per-test", pa->per_test, "Also list every test: its placed suggestions and their coverage");
  comp->add_flag("--keep-model", pa->keep_model, "Leave the cut model in the library (can it give its own part back?)");

  auto ca = std::make_shared<EvalArgs>();
  add_eval(eval, action, "correspondence",
           "Approximate correspondence search against exact all-pairs: recall, error, speedup", ca, eval_correspondence)
      ->add_option("--models-per-query", ca->models_per_query, "Library models matched per query")
      ->check(CLI::Range(1, 1000));
}

}  // namespace inspire
