// The scale benchmark (issue 31): libraries of N models made from a real library file, and
// what each costs: bytes per model on disk, opening (seconds, resident memory), retrieval per
// query, a page of suggestions for models not read yet ("cold") and once read ("warm"), and
// resident memory after the warm-up. Printed as a table and written as JSON.
//
// The first models of each library are the real library's own; the rest are COPIES of them,
// not analyses of other meshes: each copy's samples are turned by a random rotation about the
// cube's centre and jittered by 0.2% of the cube (so its local signatures, made from them, differ),
// and the finest level of its D3 and D2 takes 20% multiplicative noise (so it scans differently);
// its segments, removal signatures and recipe are the original's. Past --suggest-max models only
// the global signatures are copied and only opening and retrieval are measured. The re-ranking
// graph is built and stored as `inspire index` does up to --graph-max models; past that a random
// graph of the right shape stands in for it (opening reads it the same way).
//
//   build/scale_bench --base lpsb.inspire --query build/data/lpsb/Chair/101.off
//       --sizes 1000,4000,12654,100000 --work /tmp/scale [--json scale.json] [--threads 2]
//
// Each N is measured in a fresh process (this program with --measure), so its memory figures
// are that library's alone. Libraries are kept in --work and reused when already complete.
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "library/analyze.h"
#include "library/library_index.h"
#include "library/model_blobs.h"
#include "library/store.h"
#include "library/stored_graph.h"
#include "sampling/sample_blob.h"
#include "suggest/suggest.h"
#include "suggest/suggestion_library.h"

using namespace inspire;
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Resident memory of this process, bytes.
double rss_bytes() {
  std::ifstream f("/proc/self/statm");
  long long size = 0, resident = 0;
  f >> size >> resident;
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE));
}

std::vector<std::uint8_t> perturbed_signature(const std::vector<std::uint8_t>& blob, std::mt19937& rng) {
  HistogramPyramid p = Signature::from_bytes(blob).dequantize();
  std::normal_distribution<float> noise(1.0f, 0.2f);
  std::vector<float> level0 = p.levels[0];
  for (float& v : level0) v = std::max(0.0f, v * noise(rng));
  return Signature::quantize(make_pyramid(p.layout, p.base_bins, std::move(level0), p.channels)).to_bytes();
}

std::vector<std::uint8_t> perturbed_samples(const std::vector<std::uint8_t>& blob, std::mt19937& rng) {
  SampleSet s = samples_from_bytes(blob);
  std::normal_distribution<float> g(0.0f, 1.0f);
  const Eigen::Quaternionf q = Eigen::Quaternionf(g(rng), g(rng), g(rng), g(rng)).normalized();
  const Eigen::Matrix3f R = q.toRotationMatrix();
  const Eigen::RowVector3f c(0.5f, 0.5f, 0.5f);
  for (int i = 0; i < s.size(); ++i) {
    const Eigen::RowVector3f p = s.P.row(i);
    s.P.row(i) = (p - c) * R.transpose() + c + 0.002f * Eigen::RowVector3f(g(rng), g(rng), g(rng));
    s.N.row(i) = Eigen::RowVector3f(s.N.row(i)) * R.transpose();
  }
  return samples_to_bytes(s);
}

struct Options {
  fs::path base, work, json_out;
  std::vector<fs::path> queries;
  std::vector<int> sizes;
  int suggest_max = 12654;
  int graph_max = 20000;
  int threads = 2;
};

// A library of n models from `base` (see the file comment), in `path`; reused when complete.
// Returns the seconds it took to write (0 when reused).
double make_library(const Options& o, int n, const fs::path& path) {
  const bool with_pages = n <= o.suggest_max;
  if (fs::exists(path)) {
    const LibraryStore done = LibraryStore::open(path, OpenMode::kReadOnly);
    if (done.model_count() == n && done.get_library_blob(kLibraryBlobGraph)) return 0;
  }
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(path.string() + suffix);
  const auto t0 = std::chrono::steady_clock::now();
  const LibraryStore base = LibraryStore::open(o.base, OpenMode::kReadOnly);
  const std::vector<ModelRecord> models = base.models();
  std::vector<BlobMap> blobs;
  for (const ModelRecord& r : models) {
    BlobMap b = base.get_blobs(r.id);
    if (!with_pages) std::erase_if(b, [](const auto& kv) { return kv.first != kBlobD3 && kv.first != kBlobD2 && kv.first != "panorama"; });
    blobs.push_back(std::move(b));
  }
  LibraryStore out = LibraryStore::open(path, OpenMode::kReadWrite);
  for (const auto& [k, v] : base.meta_all()) out.meta_set(k, v);
  std::mt19937 rng(31);
  for (int i = 0; i < n; ++i) {
    const std::size_t b = static_cast<std::size_t>(i) % models.size();
    ModelRecord rec = models[b];
    BlobMap copy = blobs[b];
    if (i >= static_cast<int>(models.size())) {
      rec.path += "#copy" + std::to_string(i / models.size());
      rec.hash += "-" + std::to_string(i);
      copy[kBlobD3] = perturbed_signature(copy[kBlobD3], rng);
      copy[kBlobD2] = perturbed_signature(copy[kBlobD2], rng);
      if (with_pages) copy[kBlobSamples] = perturbed_samples(copy[kBlobSamples], rng);
    }
    out.put_model(rec, copy, Stamp::kAsGiven);
  }
  if (n <= o.graph_max) {
    update_stored_graph(out);
  } else {
    // A random graph of the right shape over exactly these models (as the load test does).
    LibrarySignatures lib = read_library_signatures(out);
    const int m = static_cast<int>(lib.records.size()), kept = 12;
    std::vector<int> nb(static_cast<std::size_t>(m) * kept);
    std::vector<float> sims(nb.size());
    std::uniform_int_distribution<int> pick(0, m - 1);
    for (int i = 0; i < m; ++i)
      for (int t = 0; t < kept; ++t) {
        int j = t == 0 ? i : pick(rng);
        if (t > 0 && j == i) j = (i + 1) % m;
        nb[static_cast<std::size_t>(i) * kept + static_cast<std::size_t>(t)] = j;
        sims[static_cast<std::size_t>(i) * kept + static_cast<std::size_t>(t)] = t == 0 ? 1.0f : 0.9f - 0.01f * static_cast<float>(t);
      }
    StoredGraph sg;
    sg.graph = NeighbourhoodGraph::from_parts(m, kept, std::move(nb), std::move(sims), 0.2f, {});
    for (int i = 0; i < m; ++i) sg.model_ids.push_back(lib.records[static_cast<std::size_t>(i)].id);
    sg.d3_checksums = lib.d3_checksums;
    out.put_library_blob(kLibraryBlobGraph, stored_graph_to_bytes(sg));
  }
  return since(t0);
}

// One library's figures, in this process (the --measure mode).
json measure(const Options& o, const fs::path& path, bool pages) {
  AnalyzeOptions ao;
  std::vector<ShapeAnalysis> queries;
  for (const fs::path& q : o.queries) queries.push_back(analyze_file(q, ao));
  std::vector<SuggestQuery> prepared;
  SuggestOptions so;
  so.threads = o.threads;
  if (pages)
    for (const ShapeAnalysis& a : queries) prepared.push_back(prepare_query(a, so));
  json j;
  const double rss0 = rss_bytes();
  const auto t0 = std::chrono::steady_clock::now();
  const LibraryStore store = LibraryStore::open(path, OpenMode::kReadOnly);
  std::optional<SuggestionLibrary> lib;
  std::optional<LibraryIndex> index;
  if (pages) {
    lib.emplace(SuggestionLibrary::load(store));
  } else {
    index.emplace(LibraryIndex::load(store));
  }
  const LibraryIndex& li = pages ? lib->index() : *index;
  j["open_s"] = since(t0);
  j["models"] = li.size();
  j["graph_stored"] = li.graph_stored();
  j["rss_open_mb"] = (rss_bytes() - rss0) / 1e6;
  j["bytes_per_model"] = static_cast<double>(fs::file_size(path)) / li.size();
  // Retrieval: every query, and 20 perturbed copies of each one's D3 and D2, searched in turn.
  std::mt19937 rng(7);
  double ms = 0, worst = 0;
  int searches = 0;
  for (const ShapeAnalysis& a : queries)
    for (int k = 0; k <= 20; ++k) {
      const Signature d3 = k == 0 ? a.d3 : Signature::from_bytes(perturbed_signature(a.d3.to_bytes(), rng));
      const Signature d2 = k == 0 ? a.d2 : Signature::from_bytes(perturbed_signature(a.d2.to_bytes(), rng));
      const auto ts = std::chrono::steady_clock::now();
      const SearchResult r = li.search(d3, d2, SearchOptions{});
      const double t = since(ts) * 1e3;
      ms += t;
      worst = std::max(worst, t);
      ++searches;
      if (r.hits.empty()) std::fprintf(stderr, "no hits?\n");
    }
  j["search_ms"] = ms / std::max(1, searches);
  j["search_worst_ms"] = worst;
  if (!pages) return j;
  // Pages: each query cold, then the first again (its models read), then after the warm-up.
  std::vector<double> cold;
  for (const SuggestQuery& q : prepared) {
    const auto ts = std::chrono::steady_clock::now();
    suggest(q, *lib, so);
    cold.push_back(since(ts));
  }
  j["page_cold_s"] = cold;
  auto ts = std::chrono::steady_clock::now();
  suggest(prepared.front(), *lib, so);
  j["page_warm_s"] = since(ts);
  j["rss_after_pages_mb"] = (rss_bytes() - rss0) / 1e6;
  ts = std::chrono::steady_clock::now();
  lib->warm_up();
  j["warm_up_s"] = since(ts);
  j["local_cache_mb"] = static_cast<double>(lib->local_bytes()) / 1e6;
  j["rss_warm_mb"] = (rss_bytes() - rss0) / 1e6;
  j["rss_warm_per_model_kb"] = (rss_bytes() - rss0 - static_cast<double>(lib->local_bytes())) / li.size() / 1e3;
  ts = std::chrono::steady_clock::now();
  suggest(prepared.back(), *lib, so);
  j["page_after_warm_up_s"] = since(ts);
  return j;
}

std::vector<int> parse_sizes(const std::string& s) {
  std::vector<int> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) out.push_back(std::stoi(item));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  std::string measure_path;
  bool measure_suggest = false;
  for (int k = 1; k < argc; ++k) {
    const std::string a = argv[k];
    auto next = [&]() -> std::string {
      if (k + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++k];
    };
    if (a == "--base") o.base = next();
    else if (a == "--work") o.work = next();
    else if (a == "--json") o.json_out = next();
    else if (a == "--query") o.queries.push_back(next());
    else if (a == "--sizes") o.sizes = parse_sizes(next());
    else if (a == "--suggest-max") o.suggest_max = std::stoi(next());
    else if (a == "--graph-max") o.graph_max = std::stoi(next());
    else if (a == "--threads") o.threads = std::stoi(next());
    else if (a == "--measure") measure_path = next();
    else if (a == "--suggest") measure_suggest = true;
    else {
      std::fprintf(stderr, "unknown argument %s (see bench/scale_bench.cpp)\n", a.c_str());
      return 2;
    }
  }
  try {
    if (!measure_path.empty()) {
      std::cout << measure(o, measure_path, measure_suggest).dump() << "\n";
      return 0;
    }
    if (o.base.empty() || o.work.empty() || o.queries.empty() || o.sizes.empty()) {
      std::fprintf(stderr, "usage: scale_bench --base LIB --query MESH [--query MESH] --sizes N,N --work DIR [--json OUT]\n");
      return 2;
    }
    fs::create_directories(o.work);
    json all = json::array();
    std::printf("%8s %10s %10s %8s %10s %10s %9s %9s %9s %10s\n", "models", "write s/m", "KB/model", "open s", "open MB",
                "search ms", "cold s", "warm s", "warm MB", "KB/model*");
    for (const int n : o.sizes) {
      const fs::path path = o.work / ("scale_" + std::to_string(n) + ".inspire");
      const double write_s = make_library(o, n, path);
      const bool with_pages = n <= o.suggest_max;
      // A fresh process for the measurement.
      std::string cmd = "'" + fs::canonical("/proc/self/exe").string() + "' --measure '" + path.string() + "'";
      for (const fs::path& q : o.queries) cmd += " --query '" + q.string() + "'";
      cmd += " --threads " + std::to_string(o.threads) + (with_pages ? " --suggest" : "");
      FILE* p = popen(cmd.c_str(), "r");
      std::string text;
      char buf[4096];
      while (p && fgets(buf, sizeof buf, p)) text += buf;
      if (!p || pclose(p) != 0) throw std::runtime_error("measurement of " + path.string() + " failed");
      json j = json::parse(text);
      j["write_s_per_model"] = write_s / n;
      all.push_back(j);
      std::printf("%8d %10.4f %10.1f %8.2f %10.0f %10.2f %9.2f %9.2f %9.0f %10.0f\n", n, write_s / n,
                  j["bytes_per_model"].get<double>() / 1e3, j["open_s"].get<double>(), j["rss_open_mb"].get<double>(),
                  j["search_ms"].get<double>(), with_pages ? j["page_cold_s"][0].get<double>() : 0.0,
                  with_pages ? j["page_warm_s"].get<double>() : 0.0, with_pages ? j["rss_warm_mb"].get<double>() : 0.0,
                  with_pages ? j["rss_warm_per_model_kb"].get<double>() : 0.0);
      std::fflush(stdout);
    }
    std::printf("(*: resident memory per model after the warm-up, the local signature cache left out)\n");
    if (!o.json_out.empty()) std::ofstream(o.json_out) << all.dump(2) << "\n";
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scale_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
