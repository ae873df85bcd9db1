// Benchmarks of the correspondence stage (BRIEF.md online step 4) on real LPSB shapes when the
// unpacked library is found (bench::lpsb_dir: $INSPIRE_LPSB_DIR, else <build>/data/lpsb),
// else on synthetic shapes: local signatures of one shape, their decoding from the store, the
// index build per query (and with borrowed subspaces), one approximate query/model pair, exact all-pairs, and one pair of the
// cross-model consensus.
// Then prints the `inspire eval correspondence` figures on a few pairs (recall, error, speed-up).
// Timings to read: the CPU column (single thread), except BM_IndexBuild/2, whose Time column is
// the wall time of a build on 2 threads.
#include <benchmark/benchmark.h>
#include <tbb/task_arena.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "descriptors/local_signature.h"
#include "eval/correspondence_eval.h"
#include "bench_util.h"
#include "search/correspondence.h"
#include "suggest/consensus.h"

namespace fs = std::filesystem;
using namespace inspire;

namespace {

// A synthetic stand-in: a lumpy closed blob with an SDF that varies over it, a third of its
// normals flipped.
SampleSet synthetic_samples(int n, std::uint64_t seed) { return bench::blob_samples(n, seed, 0.3f, 0.1f, 3); }

struct Fixture {
  SampleSet query_samples, model_samples;
  LocalSignatures query, model;
  std::vector<std::uint8_t> model_blob;
  bool real = false;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    const auto dir = bench::lpsb_dir();
    if (dir && fs::exists(*dir / "Airplane" / "61.off") && fs::exists(*dir / "Airplane" / "62.off")) {
      x.query_samples = bench::file_samples(*dir / "Airplane" / "61.off", 3000);
      x.model_samples = bench::file_samples(*dir / "Airplane" / "62.off", 3000);
      x.real = true;
    } else {
      x.query_samples = synthetic_samples(3000, 1);
      x.model_samples = synthetic_samples(3000, 2);
    }
    LocalSignatureOptions lo;
    lo.threads = 1;
    x.query = compute_local_signatures(x.query_samples, lo).signatures;
    x.model_blob = compute_local_signatures(x.model_samples, lo).signatures.to_bytes();
    x.model = LocalSignatures::from_bytes(x.model_blob);
    std::printf("correspondence_bench: %s shapes, 3000 samples each; stored local signatures %zu bytes per model\n",
                x.real ? "LPSB Airplane/61 vs Airplane/62" : "synthetic", x.model_blob.size());
    return x;
  }();
  return f;
}

void BM_LocalSignatures(benchmark::State& st) {
  const Fixture& f = fixture();
  LocalSignatureOptions lo;
  lo.threads = 1;
  for (auto _ : st) benchmark::DoNotOptimize(compute_local_signatures(f.query_samples, lo));
}
BENCHMARK(BM_LocalSignatures)->Unit(benchmark::kMillisecond);

void BM_DecodeStored(benchmark::State& st) {
  const Fixture& f = fixture();
  for (auto _ : st) benchmark::DoNotOptimize(LocalSignatures::from_bytes(f.model_blob));
  st.counters["bytes"] = static_cast<double>(f.model_blob.size());
}
BENCHMARK(BM_DecodeStored)->Unit(benchmark::kMillisecond);

// Argument: the build's threads (1: one core; 2: the two parts and their products at once, as
// a page on 2 cores builds it). Wall time.
void BM_IndexBuild(benchmark::State& st) {
  const Fixture& f = fixture();
  CorrespondenceIndexOptions o;
  o.build_threads = static_cast<int>(st.range(0));
  tbb::task_arena arena(o.build_threads);
  for (auto _ : st) {
    arena.execute([&] {
      CorrespondenceIndex idx(f.query, o);
      benchmark::DoNotOptimize(&idx);
    });
  }
}
BENCHMARK(BM_IndexBuild)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

// The same query placed in an existing index's subspaces (the rescaled query of
// suggest/query_scale.h) instead of fitting them.
void BM_IndexBorrowingSubspaces(benchmark::State& st) {
  const Fixture& f = fixture();
  const CorrespondenceIndex basis(f.query);
  for (auto _ : st) {
    CorrespondenceIndex idx(f.query, basis);
    benchmark::DoNotOptimize(&idx);
  }
}
BENCHMARK(BM_IndexBorrowingSubspaces)->Unit(benchmark::kMillisecond);

void BM_MatchApproximate(benchmark::State& st) {
  const Fixture& f = fixture();
  CorrespondenceIndexOptions io;
  io.candidates = static_cast<int>(st.range(0));
  const CorrespondenceIndex idx(f.query, io);
  CorrespondenceStats total{};
  for (auto _ : st) {
    CorrespondenceStats s;
    benchmark::DoNotOptimize(idx.match(f.model, &s));
    total.project_ms += s.project_ms;
    total.scan_ms += s.scan_ms;
    total.rerank_ms += s.rerank_ms;
  }
  const double n = static_cast<double>(st.iterations());
  st.counters["project_ms"] = total.project_ms / n;
  st.counters["scan_ms"] = total.scan_ms / n;
  st.counters["rerank_ms"] = total.rerank_ms / n;
  st.counters["ms_per_pair"] = (total.project_ms + total.scan_ms + total.rerank_ms) / n;
}
BENCHMARK(BM_MatchApproximate)->Arg(16)->Arg(24)->Arg(32)->Unit(benchmark::kMillisecond);

void BM_MatchExact(benchmark::State& st) {
  const Fixture& f = fixture();
  for (auto _ : st) benchmark::DoNotOptimize(correspondence_exact(f.model, f.query, 1));
}
BENCHMARK(BM_MatchExact)->Unit(benchmark::kMillisecond)->Iterations(2);

// One model-to-model pair of the cross-model consensus (suggest/consensus.h, default stride 12:
// 250 by 250 samples, exact), tallied by segment (here 8 stand-in segments; the tally is not
// what takes the time). SuggestionLibrary keeps each pair, so a query pays this only once per
// pair of its first models.
// The fixture's two signature sets as the consensus sees them: every ConsensusOptions::stride-th
// sample, in 8 made-up segments.
std::pair<ConsensusSamples, ConsensusSamples> consensus_pair() {
  const Fixture& f = fixture();
  auto labels = [](int n) {
    std::vector<int> l(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) l[static_cast<std::size_t>(i)] = i % 8;
    return l;
  };
  const ConsensusOptions o;
  return {consensus_samples(f.model, labels(f.model.size()), 8, o.stride),
          consensus_samples(f.query, labels(f.query.size()), 8, o.stride)};
}

void BM_ConsensusPair(benchmark::State& st) {
  const auto [a, b] = consensus_pair();
  for (auto _ : st) benchmark::DoNotOptimize(segment_affinity(a, b));
}
BENCHMARK(BM_ConsensusPair)->Unit(benchmark::kMillisecond);

// Both directions of the pair from one pass (what SuggestionLibrary::affinity makes).
void BM_ConsensusPairBoth(benchmark::State& st) {
  const auto [a, b] = consensus_pair();
  for (auto _ : st) benchmark::DoNotOptimize(segment_affinities(a, b));
}
BENCHMARK(BM_ConsensusPairBoth)->Unit(benchmark::kMillisecond);

void BM_PairSimilarity(benchmark::State& st) {
  const Fixture& f = fixture();
  int i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(correspondence(f.model, i % f.model.size(), f.query, (i * 7) % f.query.size()));
    ++i;
  }
}
BENCHMARK(BM_PairSimilarity)->Unit(benchmark::kNanosecond);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (const auto dir = bench::lpsb_dir()) {
    CorrespondenceEvalOptions eo;
    eo.max_queries = 4;
    eo.models_per_query = 2;
    const CorrespondenceEvalResult r = evaluate_correspondence(*dir, eo);
    std::cout << "eval correspondence (" << r.count << " LPSB pairs): " << to_json(r).dump() << "\n";
  } else {
    std::cout << "eval correspondence: LPSB data not found (set INSPIRE_LPSB_DIR); skipped\n";
  }
  return 0;
}
