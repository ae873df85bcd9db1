// Local signatures at index time (BRIEF.md offline step 7): compute_local_signatures on one core
// for a few real LPSB models (bench::lpsb_dir: $INSPIRE_LPSB_DIR, else <build>/data/lpsb),
// else for a synthetic blob; 3000 samples each, SDF from the real step. Read the CPU column: the
// CPU time per model. Samples and SDF are prepared once, outside the timed loop. Also, per
// model, the local removal cue's signature sets at its default context (every 8th sample).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "descriptors/local_signature.h"
#include "sampling/sample_surface.h"
#include "bench_util.h"

namespace fs = std::filesystem;
using namespace inspire;

namespace {

// One model of each of a few classes (fixed choice, so runs compare).
const std::vector<std::pair<std::string, std::string>> kModels = {
    {"Airplane", "61.off"}, {"Chair", "101.off"}, {"Human", "1.off"}, {"Mech", "321.off"}, {"Vase", "361.off"}};

// A sphere of radius 0.35, normals all outward.
SampleSet synthetic(int n) { return bench::blob_samples(n, 1, 0.35f, 0.0f, 0); }

void BM_LocalSignaturesPerModel(benchmark::State& st, SampleSet samples) {
  LocalSignatureOptions lo;
  lo.threads = 1;
  for (auto _ : st) benchmark::DoNotOptimize(compute_local_signatures(samples, lo));
  st.counters["samples"] = samples.size();
}

// The local removal cue's sets (suggest/local_removal.h): every `stride`-th sample of a model,
// normals oriented (kAuto, its whole context) or as given (kAsGiven, its subsets), with every
// sample's signatures or only every `probe_stride`-th sample's (each from the whole subsample).
void BM_LocalSignaturesSubsample(benchmark::State& st, SampleSet samples, int stride, int probe_stride,
                                 NormalOrientation orientation) {
  std::vector<int> idx, probes;
  for (int i = 0; i < samples.size(); i += stride) idx.push_back(i);
  for (int k = 0; k < static_cast<int>(idx.size()); k += probe_stride) probes.push_back(k);
  const SampleSet sub = sample_subset(samples, idx);
  LocalSignatureOptions lo;
  lo.threads = 1;
  lo.orientation = orientation;
  for (auto _ : st)
    benchmark::DoNotOptimize(probe_stride == 1 ? compute_local_signatures(sub, lo) : compute_local_signatures_of(sub, probes, lo));
  st.counters["samples"] = sub.size();
  st.counters["probes"] = static_cast<double>(probe_stride == 1 ? idx.size() : probes.size());
  st.SetLabel(orientation == NormalOrientation::kAuto ? "oriented" : "as given");
}

}  // namespace

int main(int argc, char** argv) {
  const auto dir = bench::lpsb_dir();
  int registered = 0;
  if (dir)
    for (const auto& [cls, id] : kModels) {
      const fs::path f = *dir / cls / id;
      if (!fs::exists(f)) continue;
      const SampleSet samples = bench::file_samples(f);
      benchmark::RegisterBenchmark(("BM_LocalSignatures/" + cls + "/" + id).c_str(), BM_LocalSignaturesPerModel, samples)
          ->Unit(benchmark::kMillisecond);
      for (const int probe_stride : {1, 2})
        for (const NormalOrientation o : {NormalOrientation::kAuto, NormalOrientation::kAsGiven})
          benchmark::RegisterBenchmark(("BM_LocalSignaturesSubsample8/" + cls + "/" + id + "/probes" + std::to_string(probe_stride)).c_str(),
                                       BM_LocalSignaturesSubsample, samples, 8, probe_stride, o)
              ->Unit(benchmark::kMillisecond);
      ++registered;
    }
  if (registered == 0)
    benchmark::RegisterBenchmark("BM_LocalSignatures/synthetic", BM_LocalSignaturesPerModel, synthetic(3000))
        ->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
