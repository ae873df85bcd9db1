// inspire eval retrieval|segmentation|suggestion|correspondence
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

#include "cli/subcommands.h"
#include "core/error.h"
#include "core/progress.h"
#include "eval/correspondence_eval.h"
#include "eval/retrieval_eval.h"
#include "eval/segmentation_eval.h"
#include "eval/suggestion_eval.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

struct EvalArgs {
  std::string library_data, query_data;
  int max_queries = 0;
  int threads = 0;
  int samples = 3000;
  bool json = false;
  bool quiet = false;
  bool no_rerank = false;
};

void print(const nlohmann::json& j, bool as_json) {
  if (as_json) {
    std::cout << j.dump(2) << "\n";
    return;
  }
  for (const auto& [k, v] : j.items())
    if (!v.is_object()) std::cout << k << ": " << v.dump() << "\n";
  for (const auto& [k, v] : j.items())
    if (v.is_object()) std::cout << k << ": " << v.dump() << "\n";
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

int run_eval_retrieval(const EvalArgs& a) {
  RetrievalEvalOptions o;
  o.max_queries = a.max_queries;
  o.threads = a.threads;
  o.analyze.sampling.count = a.samples;
  o.rerank = !a.no_rerank;
  std::optional<fs::path> q;
  if (!a.query_data.empty()) q = a.query_data;
  RetrievalEvalResult r;
  {
    LazyBar bar{a.quiet, nullptr};
    r = evaluate_retrieval(a.library_data, q, o, bar.fn());
  }
  print(to_json(r), a.json);
  return 0;
}

int run_eval_suggestion(const EvalArgs& a) {
  SuggestionEvalOptions o;
  o.max_queries = a.max_queries;
  o.threads = a.threads;
  o.analyze.sampling.count = a.samples;
  SuggestionEvalResult r;
  {
    LazyBar bar{a.quiet, nullptr};
    r = evaluate_suggestions(a.library_data, o, bar.fn());
  }
  print(to_json(r), a.json);
  return 0;
}

int run_eval_correspondence(const EvalArgs& a, int models_per_query) {
  CorrespondenceEvalOptions o;
  if (a.max_queries > 0) o.max_queries = a.max_queries;
  o.models_per_query = models_per_query;
  o.threads = a.threads;
  o.sampling.count = a.samples;
  if (!a.query_data.empty()) o.query_dir = a.query_data;
  CorrespondenceEvalResult r;
  {
    LazyBar bar{a.quiet, nullptr};
    r = evaluate_correspondence(a.library_data, o, bar.fn());
  }
  print(to_json(r), a.json);
  return 0;
}

// inspire eval segmentation: Rand Index error against the human segmentations and the
// part labels (BRIEF.md); --per-model also lists every model.
int run_eval_segmentation(const EvalArgs& a, bool per_model) {
  SegmentationEvalOptions o;
  o.max_queries = a.max_queries;
  o.threads = a.threads;
  o.analyze.sampling.count = a.samples;
  SegmentationEvalResult r;
  {
    LazyBar bar{a.quiet, nullptr};
    r = evaluate_segmentation(a.library_data, o, bar.fn());
  }
  print(to_json(r, per_model), a.json);
  return 0;
}

void add_common(CLI::App* s, EvalArgs& a) {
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
}

}  // namespace

void register_eval_commands(CLI::App& app, Action& action) {
  CLI::App* eval = app.add_subcommand("eval", "Measure quality and speed on a labeled model folder");
  eval->require_subcommand(1);
  auto ra = std::make_shared<EvalArgs>();
  CLI::App* ret = eval->add_subcommand("retrieval", "Retrieval: nn, ft, st, dcg of D3 beside the D2 baseline");
  add_common(ret, *ra);
  ret->add_flag("--no-rerank", ra->no_rerank, "Score D3 by raw similarity only (paper), without the neighbourhood re-ranking");
  ret->callback([&action, ra] { action = [ra] { return run_eval_retrieval(*ra); }; });

  auto ga = std::make_shared<EvalArgs>();
  auto seg_per_model = std::make_shared<bool>(false);
  CLI::App* segc = eval->add_subcommand("segmentation", "Segmentation: Rand Index error against human segmentations and labels");
  add_common(segc, *ga);
  segc->add_flag("--per-model", *seg_per_model, "Also list every model's figures");
  segc->callback([&action, ga, seg_per_model] {
    action = [ga, seg_per_model] { return run_eval_segmentation(*ga, *seg_per_model); };
  });

  auto sa = std::make_shared<EvalArgs>();
  CLI::App* sug = eval->add_subcommand("suggestion", "Part completion: hit@4, hit@12, novelty@12, purity");
  add_common(sug, *sa);
  sug->callback([&action, sa] { action = [sa] { return run_eval_suggestion(*sa); }; });

  auto ca = std::make_shared<EvalArgs>();
  auto pairs_per_query = std::make_shared<int>(CorrespondenceEvalOptions{}.models_per_query);
  CLI::App* cor = eval->add_subcommand(
      "correspondence", "Approximate correspondence search against exact all-pairs: recall, error, speedup");
  add_common(cor, *ca);
  cor->add_option("--models-per-query", *pairs_per_query, "Library models matched per query")
      ->check(CLI::Range(1, 1000));
  cor->callback([&action, ca, pairs_per_query] {
    action = [ca, pairs_per_query] { return run_eval_correspondence(*ca, *pairs_per_query); };
  });
}

}  // namespace inspire
