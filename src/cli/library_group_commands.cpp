// inspire library merge (the `library` group: operations on whole library files)
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <memory>

#include "cli/subcommands.h"
#include "core/error.h"
#include "core/printable.h"
#include "core/progress.h"
#include "library/merge.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

struct MergeArgs {
  std::vector<std::string> inputs;
  std::string library;
  bool replace = false;
  bool quiet = false;
  bool json = false;
};

int run_merge(const MergeArgs& a) {
  std::vector<fs::path> inputs(a.inputs.begin(), a.inputs.end());
  MergeOptions o;
  o.replace = a.replace;
  std::unique_ptr<ProgressBar> bar;  // made when the model count is known
  const MergeResult r = merge_libraries(inputs, a.library, o, [&](std::size_t done, std::size_t total) {
    if (!bar) bar = std::make_unique<ProgressBar>("merging", total, !a.quiet);
    bar->set(done);
  });
  if (bar) bar->finish();
  if (a.json) {
    nlohmann::json conflicts = nlohmann::json::array();
    for (const MergeConflict& c : r.conflicts)
      conflicts.push_back({{"path", c.path}, {"kept_from", c.kept_from}, {"dropped_from", c.dropped_from},
                           {"kept_indexed_at", c.kept_indexed_at}, {"dropped_indexed_at", c.dropped_indexed_at},
                           {"same_content", c.same_content}});
    const nlohmann::json j = {{"library", a.library},
                              {"inputs", r.inputs},
                              {"models", r.models},
                              {"failures", r.failures},
                              {"conflicts", conflicts},
                              {"notes", r.notes},
                              {"graph", {{"action", to_string(r.graph.action)}, {"models", r.graph.models}, {"seconds", r.graph.seconds}}},
                              {"seconds", r.seconds}};
    std::cout << json_text(j, 2) << "\n";
    return 0;
  }
  for (const MergeConflict& c : r.conflicts)
    std::printf("%s: in %s and %s: kept %s's (indexed at %lld, %s %lld)%s\n", printable(c.path).c_str(),
                printable(c.kept_from).c_str(), printable(c.dropped_from).c_str(), printable(c.kept_from).c_str(),
                static_cast<long long>(c.kept_indexed_at),
                c.kept_indexed_at == c.dropped_indexed_at ? "the same as" : "newer than",
                static_cast<long long>(c.dropped_indexed_at), c.same_content ? "; same content" : "");
  for (const std::string& n : r.notes) std::printf("note: %s\n", printable(n).c_str());
  std::printf("merged %d libraries into %s: %d models, %d failed files recorded, %zu paths in several inputs; "
              "re-ranking graph built over %d models in %.1f s; %.1f s in all\n",
              r.inputs, printable(a.library).c_str(), r.models, r.failures, r.conflicts.size(), r.graph.models,
              r.graph.seconds, r.seconds);
  return 0;
}

}  // namespace

void register_library_group_commands(CLI::App& app, Action& action) {
  CLI::App* library = app.add_subcommand("library", "Operations on whole library files (merge)");
  library->require_subcommand(1);
  auto ma = std::make_shared<MergeArgs>();
  CLI::App* merge = library->add_subcommand(
      "merge", "Merge libraries (e.g. the shards of `inspire index --shard K/N`) into one, and build its re-ranking graph");
  merge->add_option("inputs", ma->inputs, "Library files to merge")->required();
  merge->add_option("--library,-l", ma->library, "Output library file (written beside itself, then renamed into place)")
      ->required();
  merge->add_flag("--replace", ma->replace, "Replace the output when it exists and is not one of the inputs");
  merge->add_flag("--quiet,-q", ma->quiet, "No progress bar");
  merge->add_flag("--json", ma->json, "Print the summary as JSON");
  merge->callback([&action, ma] { action = [ma] { return run_merge(*ma); }; });
}

}  // namespace inspire
