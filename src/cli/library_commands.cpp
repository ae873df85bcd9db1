// inspire index / inspire search
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>

#include "cli/subcommands.h"
#include "core/error.h"
#include "core/printable.h"
#include "core/progress.h"
#include "library/indexer.h"
#include "library/library_index.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

struct IndexArgs {
  std::vector<std::string> inputs;
  std::string library;
  int threads = 0;
  int samples = 3000;
  bool force = false;
  bool retry_failed = false;
  std::string shard;
  bool quiet = false;
  bool json = false;
};

int run_index(const IndexArgs& a) {
  IndexOptions o;
  o.threads = a.threads;
  o.force = a.force;
  o.retry_failed = a.retry_failed;
  o.analyze.sampling.count = a.samples;
  if (!a.shard.empty()) o.shard = parse_shard(a.shard);
  std::vector<fs::path> inputs(a.inputs.begin(), a.inputs.end());
  auto files = collect_mesh_files(inputs);
  if (files.empty()) throw InputError("no mesh files found in the given inputs");
  // A shard with no files of its own is fine (an empty library): N may exceed the file count.
  std::erase_if(files, [&](const fs::path& f) { return !in_shard(f, o.shard); });
  ProgressBar bar("indexing", files.size(), !a.quiet);
  IndexResult r = index_library(inputs, a.library, o, bar.callback(), [&](const IndexFileError& e) {
    // One line per file that cannot be used as it happens; the run goes on. Files refused by an
    // earlier run are listed in the summary only.
    if (e.earlier) return;
    std::fprintf(stderr, "%sinspire: skipped %s: %s\n", stderr_is_terminal() ? "\r\033[K" : "", printable(e.path).c_str(),
                 printable(e.message).c_str());
  });
  bar.finish();
  if (a.json) {
    nlohmann::json refused = nlohmann::json::array();
    for (const IndexFileError& e : r.errors)
      refused.push_back({{"path", e.path}, {"message", e.message}, {"earlier", e.earlier}});
    nlohmann::json j = {{"added", r.added},     {"updated", r.updated}, {"unchanged", r.unchanged},
                        {"failed", r.failed}, {"upgraded", r.upgraded}, {"repaired", r.repaired},
                        {"refused_before", r.refused_before}, {"panoramas_added", r.panoramas_added},
                        {"refused", refused}, {"seconds", r.seconds},
                        {"cpu_seconds_per_model", r.cpu_seconds_per_model}, {"bytes_reclaimed", r.bytes_reclaimed},
                        {"library", a.library}};
    if (o.shard.sharded())
      j["shard"] = {{"index", o.shard.index}, {"count", o.shard.count}, {"files", files.size()}, {"other_shards", r.other_shards}};
    if (o.store_graph)
      j["graph"] = {{"action", r.graph_error.empty() ? to_string(r.graph.action) : "failed"}, {"models", r.graph.models},
                    {"rows_scanned", r.graph.rows_scanned}, {"seconds", r.graph.seconds}, {"error", r.graph_error}};
    std::cout << json_text(j, 2) << "\n";
  } else {
    std::printf("indexed %zu files into %s: %d added, %d updated, %d unchanged, %d upgraded, %d repaired, %d failed, "
                "%d refused before in %.1f s (%.3f s per model per core)\n",
                files.size(), a.library.c_str(), r.added, r.updated, r.unchanged, r.upgraded, r.repaired, r.failed,
                r.refused_before, r.seconds, r.cpu_seconds_per_model);
    if (r.panoramas_added > 0) std::printf("panoramas added to %d models of an older library\n", r.panoramas_added);
    if (r.bytes_reclaimed > 0)
      std::printf("stored local signatures replaced by recipes: the file shrank by %.1f MB\n", static_cast<double>(r.bytes_reclaimed) / 1e6);
    if (o.shard.sharded())
      std::printf("shard %d/%d: %zu files of this shard, %d left to the other shards\n", o.shard.index, o.shard.count,
                  files.size(), r.other_shards);
    if (!r.graph_error.empty())
      std::printf("re-ranking graph not stored (%s); search builds it at load\n", r.graph_error.c_str());
    else if (r.graph.action != GraphUpdateResult::Action::kCurrent)
      std::printf("re-ranking graph %s over %d models (%d rows scanned) in %.1f s\n", to_string(r.graph.action),
                  r.graph.models, r.graph.rows_scanned, r.graph.seconds);
    if (!r.errors.empty()) std::printf("files not in the library:\n");
    for (const IndexFileError& e : r.errors)
      std::printf("  %s: %s%s\n", printable(e.path).c_str(), printable(e.message).c_str(),
                  e.earlier ? " (refused by an earlier run and unchanged; --retry-failed tries again)" : "");
  }
  // Partial success is success; nothing usable at all is a failure.
  const int usable = r.added + r.updated + r.unchanged + r.upgraded + r.repaired;
  return r.failed + r.refused_before > 0 && usable == 0 ? 1 : 0;
}

struct SearchArgs {
  std::string mesh, library;
  int top = 12;
  float lambda = 0.3f;
  bool json = false;
  bool d2 = false;
  bool no_rerank = false;
};

int run_search(const SearchArgs& a) {
  LibraryStore store = LibraryStore::open(a.library, OpenMode::kReadOnly);
  const LibraryIndex index = LibraryIndex::load(store);
  warn_damaged(index.damaged());
  if (index.size() == 0) throw InputError(a.library + ": the library has no indexed models");
  if (!index.graph_note().empty() && !a.no_rerank && !a.d2) std::fprintf(stderr, "note: %s\n", index.graph_note().c_str());
  AnalyzeOptions ao;
  if (auto n = store.meta_get("samples")) ao.sampling.count = std::stoi(*n);
  const ShapeAnalysis q = analyze_file(a.mesh, ao);
  SearchOptions so;
  so.top = a.top;
  so.lambda = a.lambda;
  so.use_d2 = a.d2;
  so.rerank = !a.no_rerank;
  const SearchResult r = index.search(q.d3, q.d2, so, q.panorama);
  if (a.json) {
    nlohmann::json hits = nlohmann::json::array();
    for (std::size_t k = 0; k < r.hits.size(); ++k) {
      const auto& h = r.hits[k];
      const ModelRecord& m = index.models()[static_cast<std::size_t>(h.index)];
      hits.push_back({{"rank", k + 1}, {"relevance_rank", h.relevance_rank}, {"similarity", h.similarity},
                      {"class", m.class_name}, {"path", m.path}, {"model_id", m.id}});
    }
    nlohmann::json j = {{"query", a.mesh}, {"lambda", a.lambda}, {"results", hits}, {"scan_ms", r.scan_ms},
                        {"library_models", index.size()}};
    std::cout << json_text(j, 2) << "\n";
  } else {
    std::printf("%-5s %-9s %-10s %-12s %s\n", "rank", "relevance", "similarity", "class", "path");
    for (std::size_t k = 0; k < r.hits.size(); ++k) {
      const auto& h = r.hits[k];
      const ModelRecord& m = index.models()[static_cast<std::size_t>(h.index)];
      std::printf("%-5zu %-9d %-10.4f %-12s %s\n", k + 1, h.relevance_rank, h.similarity, m.class_name.c_str(),
                  m.path.c_str());
    }
    std::printf("(%d library models, diversified with lambda %.2f; scan %.2f ms)\n", index.size(), a.lambda, r.scan_ms);
  }
  return 0;
}

}  // namespace

bool stderr_is_terminal() { return isatty(fileno(stderr)) != 0; }

void warn_damaged(const std::vector<DamagedModel>& damaged) {
  for (const DamagedModel& d : damaged) std::fprintf(stderr, "warning: %s\n", printable(d.message).c_str());
}

void register_library_commands(CLI::App& app, Action& action) {
  auto ia = std::make_shared<IndexArgs>();
  CLI::App* index = app.add_subcommand("index", "Add meshes (files or folders, searched recursively) to a library");
  index->add_option("inputs", ia->inputs, "Mesh files or folders")->required();
  index->add_option("--library,-l", ia->library, "Library file (created when missing)")->required();
  index->add_option("--threads,-j", ia->threads, "Worker threads (default: all cores)")->check(CLI::NonNegativeNumber);
  index->add_option("--samples", ia->samples, "Surface samples per model (paper: 3000)")->check(CLI::Range(100, 100000));
  index->add_flag("--force", ia->force, "Re-analyze files even when unchanged (failed ones too)");
  index->add_flag("--retry-failed", ia->retry_failed, "Try again the files an earlier run refused, even when unchanged");
  index->add_option("--shard", ia->shard,
                    "K/N: index only shard K (0-based) of N, chosen by a hash of each file's absolute path, into "
                    "this library (merge the N libraries with `inspire library merge`)");
  index->add_flag("--quiet,-q", ia->quiet, "No progress bar");
  index->add_flag("--json", ia->json, "Print the summary as JSON");
  index->callback([&action, ia] { action = [ia] { return run_index(*ia); }; });

  auto sa = std::make_shared<SearchArgs>();
  CLI::App* search = app.add_subcommand("search", "Rank library models by similarity of gross structure to a mesh");
  search->add_option("mesh", sa->mesh, "Query mesh file")->required();
  search->add_option("--library,-l", sa->library, "Library file")->required();
  search->add_option("--top,-k", sa->top, "Number of results")->check(CLI::Range(1, 100000));
  search->add_option("--lambda", sa->lambda, "MMR diversity: 1 = plain ranking, 0 = most diverse (paper: 0.3)")
      ->check(CLI::Range(0.0, 1.0));
  search->add_flag("--d2", sa->d2, "Rank by the D2 baseline instead of D3");
  search->add_flag("--no-rerank", sa->no_rerank, "Rank by raw D3 similarity (paper), without the neighbourhood re-ranking");
  search->add_flag("--json", sa->json, "Print JSON");
  search->footer(
      "Columns: rank = place in the diversified list (MMR, --lambda); relevance = the model's rank by relevance alone, "
      "before diversification (D3 re-ranked by shared neighbourhoods; raw D3 with --no-rerank, D2 with --d2); "
      "similarity = D3 (or D2) signature similarity of the model to the query, 0..1, 1 for identical signatures.");
  search->callback([&action, sa] { action = [sa] { return run_search(*sa); }; });
}

}  // namespace inspire
