// Load time with and without the stored re-ranking graph: a measurement, not a check (it
// asserts no time), skipped unless asked for.
//
//   INSPIRE_SCALE_LIBRARY=/tmp/lpsb.inspire build/library_load_scale_test
//       LibraryIndex::load of that library as it is (graph stored or not), printed.
//   INSPIRE_SCALE_LIBRARY=... INSPIRE_SCALE_MODELS=2470,12654 build/library_load_scale_test
//       synthetic libraries of N signatures (the library's d3 and d2 signatures, each copy's
//       level 0 perturbed by 20% noise and requantized): the graph built from scratch (what a
//       load did before), stored, decoded and used (what a load does now), and updated after
//       10 models are added. Past INSPIRE_SCALE_BUILD_MAX (default 20000) the graph is not
//       built (an hour at 100k) but a random one of the right shape stands in for the rest.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <optional>
#include <random>
#include <sstream>

#include "library/library_index.h"
#include "library/stored_graph.h"

using namespace inspire;

namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Signature perturbed(const Signature& s, std::mt19937& rng) {
  HistogramPyramid p = s.dequantize();
  std::normal_distribution<float> noise(1.0f, 0.2f);
  std::vector<float> level0 = p.levels[0];
  for (float& v : level0) v = std::max(0.0f, v * noise(rng));
  return Signature::quantize(make_pyramid(p.layout, p.base_bins, std::move(level0), p.channels));
}

}  // namespace

TEST(LibraryLoadScale, LoadOfALibraryFile) {
  const char* lib = std::getenv("INSPIRE_SCALE_LIBRARY");
  if (!lib) GTEST_SKIP() << "set INSPIRE_SCALE_LIBRARY to a library file";
  const LibraryStore store = LibraryStore::open(lib, OpenMode::kReadOnly);
  for (int run = 0; run < 3; ++run) {
    const auto t0 = std::chrono::steady_clock::now();
    const LibraryIndex li = LibraryIndex::load(store);
    std::printf("load %s: %d models, graph %s, %.3f s\n", lib, li.size(), li.graph_stored() ? "stored" : "built", since(t0));
  }
}

TEST(LibraryLoadScale, SyntheticLibraries) {
  const char* lib = std::getenv("INSPIRE_SCALE_LIBRARY");
  const char* sizes = std::getenv("INSPIRE_SCALE_MODELS");
  if (!lib || !sizes) GTEST_SKIP() << "set INSPIRE_SCALE_LIBRARY and INSPIRE_SCALE_MODELS";
  const LibraryStore store = LibraryStore::open(lib, OpenMode::kReadOnly);
  const LibrarySignatures base = read_library_signatures(store);
  ASSERT_FALSE(base.d3.empty());
  std::stringstream list(sizes);
  std::string item;
  std::mt19937 rng(1);
  while (std::getline(list, item, ',')) {
    const int n = std::stoi(item);
    std::vector<ModelRecord> records(static_cast<std::size_t>(n));
    std::vector<Signature> d3, d2;
    for (int i = 0; i < n; ++i) {
      records[static_cast<std::size_t>(i)].id = i + 1;
      const std::size_t b = static_cast<std::size_t>(i) % base.d3.size();
      d3.push_back(i < static_cast<int>(base.d3.size()) ? base.d3[b] : perturbed(base.d3[b], rng));
      d2.push_back(base.d2[b]);
    }
    // Past INSPIRE_SCALE_BUILD_MAX models (default 20000) nothing is built: the stored graph
    // is a random one of the right shape, for the timings of reading and updating it.
    const char* build_max = std::getenv("INSPIRE_SCALE_BUILD_MAX");
    const bool build = n <= (build_max ? std::stoi(build_max) : 20000);
    auto t0 = std::chrono::steady_clock::now();
    double t_built = -1;
    std::optional<LibraryIndex> built;
    if (build) {
      built = LibraryIndex::from_signatures(records, d3, d2);
      t_built = since(t0);
    }

    // Stored: the graph made once (as index time does), encoded, then decoded and used.
    SignatureIndex index;
    for (const Signature& s : d3) index.add(s);
    index.commit();
    StoredGraph sg;
    if (build) {
      sg.graph = NeighbourhoodGraph::build(n, [&](int i) { return index.scan(d3[static_cast<std::size_t>(i)]); });
    } else {
      const int kept = 12;
      std::vector<int> nb(static_cast<std::size_t>(n) * kept);
      std::vector<float> sims(nb.size());
      std::uniform_int_distribution<int> pick(0, n - 1);
      for (int i = 0; i < n; ++i)
        for (int t = 0; t < kept; ++t) {
          int j = t == 0 ? i : pick(rng);
          if (t > 0 && j == i) j = (i + 1) % n;
          nb[static_cast<std::size_t>(i) * kept + static_cast<std::size_t>(t)] = j;
          sims[static_cast<std::size_t>(i) * kept + static_cast<std::size_t>(t)] = t == 0 ? 1.0f : 0.9f - 0.01f * static_cast<float>(t);
        }
      sg.graph = NeighbourhoodGraph::from_parts(n, kept, std::move(nb), std::move(sims), 0.2f, {});
    }
    for (int i = 0; i < n; ++i) {
      sg.model_ids.push_back(i + 1);
      sg.d3_checksums.push_back(static_cast<std::uint64_t>(i));
    }
    const std::vector<std::uint8_t> bytes = stored_graph_to_bytes(sg);
    t0 = std::chrono::steady_clock::now();
    StoredGraph back = stored_graph_from_bytes(bytes);
    const double t_decode = since(t0);
    t0 = std::chrono::steady_clock::now();
    const LibraryIndex stored = LibraryIndex::from_signatures(records, d3, d2, std::move(back.graph));
    const double t_stored = since(t0) + t_decode;
    const Signature q = perturbed(base.d3[0], rng);
    if (built) {
      EXPECT_EQ(built->ranking_scores(q, false, true), stored.ranking_scores(q, false, true));
    }

    // Update after 10 models are added.
    std::vector<Signature> d3b = d3;
    for (int i = 0; i < 10; ++i) d3b.push_back(perturbed(base.d3[static_cast<std::size_t>(i)], rng));
    SignatureIndex index_b;
    for (const Signature& s : d3b) index_b.add(s);
    index_b.commit();
    std::vector<int> previous_of(d3b.size(), -1);
    for (int i = 0; i < n; ++i) previous_of[static_cast<std::size_t>(i)] = i;
    int stride_seen = 0;
    std::vector<SignatureIndex> classes;
    std::once_flag made;
    t0 = std::chrono::steady_clock::now();
    NeighbourhoodGraph::UpdateStats st;
    const NeighbourhoodGraph up = NeighbourhoodGraph::update(
        sg.graph, previous_of, static_cast<int>(d3b.size()),
        [&](int i) { return index_b.scan(d3b[static_cast<std::size_t>(i)]); },
        [&](int i, int first, int stride) {
          std::call_once(made, [&] {
            stride_seen = stride;
            classes.resize(static_cast<std::size_t>(stride));
            for (std::size_t j = 0; j < d3b.size(); ++j) classes[j % static_cast<std::size_t>(stride)].add(d3b[j]);
            for (auto& c : classes) c.commit();
          });
          const auto all = classes[static_cast<std::size_t>(first % stride)].scan(d3b[static_cast<std::size_t>(i)]);
          return std::vector<float>(all.begin() + first / stride, all.end());
        },
        {}, &st);
    const double t_update = since(t0);
    std::printf("n %6d: graph built at load %.2f s | stored graph %.1f MB, decoded %.3f s, load with it %.3f s | "
                "update for +10 models %.2f s (%s, %d rows, %lld median similarities, stride %d)\n",
                n, t_built, static_cast<double>(bytes.size()) / 1e6, t_decode, t_stored, t_update,
                st.rebuilt ? "rebuilt" : "incremental", st.rows_scanned, st.strided_similarities, stride_seen);
    EXPECT_EQ(up.size(), n + 10);
  }
}
