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
#include "eval/retrieval_eval.h"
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
  ret->callback([&action, ra] { action = [ra] { return run_eval_retrieval(*ra); }; });

  auto sa = std::make_shared<EvalArgs>();
  CLI::App* sug = eval->add_subcommand("suggestion", "Part completion: hit@4, hit@12, novelty@12, purity");
  add_common(sug, *sa);
  sug->callback([&action, sa] { action = [sa] { return run_eval_suggestion(*sa); }; });
}

}  // namespace inspire
