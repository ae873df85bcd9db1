// Global signature benchmarks: D3 / D2 build time for 3000 samples, one D3 compare, the segment
// shapes of one model, and a scan of 1,193 stored D3 signatures (the paper's library size; brief
// targets: compare <= 5 us, scan <= 10 ms, one core).
//
// Uses real shapes from the labeled library (bench::lpsb_dir: $INSPIRE_LPSB_DIR, else
// <build>/data/lpsb) when present:
// loaded, normalized to the unit cube, 3000 samples, real SDF. Otherwise a synthetic shape.
// Also reports level-0 occupancy (share of non-zero D3 bins) and blob sizes as counters.
#include <algorithm>

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <random>
#include <vector>

#include "descriptors/d2.h"
#include "descriptors/d3.h"
#include "descriptors/histogram_pyramid.h"
#include "descriptors/shape_diameter.h"
#include "geometry/normalize.h"
#include "io/load_mesh.h"
#include "sampling/sample_surface.h"
#include "suggest/segment_signature.h"
#include "bench_util.h"

namespace inspire {
namespace {

namespace fs = std::filesystem;

SampleSet synthetic_samples(int n, std::uint64_t seed) {
  // Points on a few boxes' worth of surface with a smooth SDF-like field.
  std::mt19937 rng(static_cast<unsigned>(seed));
  std::uniform_real_distribution<float> u(0, 1);
  SampleSet s;
  s.P.resize(n, 3);
  s.sdf.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    Vec3 p(u(rng), 0.2f + 0.6f * u(rng), 0.4f + 0.2f * u(rng));
    p[i % 3] = (u(rng) < 0.5f) ? 0.1f : 0.9f;
    s.P.row(i) = p;
    s.sdf[static_cast<size_t>(i)] = 0.05f + 0.3f * u(rng) * u(rng);
  }
  return s;
}

// Real shapes (up to `max_models`, spread over classes) with 3000 samples and SDF.
const std::vector<SampleSet>& shapes() {
  static const std::vector<SampleSet> all = [] {
    std::vector<SampleSet> out;
    if (const auto dir = bench::lpsb_dir()) {
      for (const fs::path& c : test::class_folders(*dir)) {
        const std::vector<fs::path> offs = test::off_models(c);
        if (offs.empty()) continue;
        try {
          Mesh m = load_mesh(offs.front()).mesh;
          normalize_to_unit_cube(m);
          SampleSet s = sample_surface(m, {});
          compute_shape_diameter(m, s);
          out.push_back(std::move(s));
        } catch (const std::exception&) {
        }
        if (out.size() >= 12) break;
      }
    }
    if (out.empty())
      for (int k = 0; k < 4; ++k) out.push_back(synthetic_samples(3000, static_cast<std::uint64_t>(k + 1)));
    return out;
  }();
  return all;
}

const std::vector<Signature>& d3_signatures() {
  static const std::vector<Signature> sigs = [] {
    std::vector<Signature> v;
    for (const SampleSet& s : shapes()) v.push_back(d3_signature(s));
    return v;
  }();
  return sigs;
}

void BM_D3Build(benchmark::State& state) {
  const SampleSet& s = shapes()[0];
  D3Options o;
  o.parallel = state.range(0) != 0;
  for (auto _ : state) benchmark::DoNotOptimize(compute_d3(s, o));
  state.counters["samples"] = s.size();
}
BENCHMARK(BM_D3Build)->ArgName("parallel")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_D3BuildSubsampled(benchmark::State& state) {
  const SampleSet& s = shapes()[0];
  D3Options o;
  o.parallel = false;
  o.max_pairs = state.range(0);
  for (auto _ : state) benchmark::DoNotOptimize(compute_d3(s, o));
}
BENCHMARK(BM_D3BuildSubsampled)->ArgName("max_pairs")->Arg(500000)->Unit(benchmark::kMillisecond);

// The segment shapes of one model (SuggestionLibrary::segment_shapes), its samples cut into 8
// slabs along x as stand-in segments.
void BM_SegmentShapes(benchmark::State& state) {
  const SampleSet& s = shapes()[0];
  const float lo = s.P.col(0).minCoeff(), hi = s.P.col(0).maxCoeff();
  std::vector<int> label(static_cast<std::size_t>(s.size()));
  for (int i = 0; i < s.size(); ++i)
    label[static_cast<std::size_t>(i)] = std::clamp(static_cast<int>((s.P(i, 0) - lo) / (hi - lo + 1e-6f) * 8.0f), 0, 7);
  for (auto _ : state) benchmark::DoNotOptimize(segment_signatures(s, label, 8));
  std::size_t bytes = 0;
  for (const Signature& g : segment_signatures(s, label, 8)) bytes += g.to_bytes().size();
  state.counters["samples"] = s.size();
  state.counters["bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_SegmentShapes)->Unit(benchmark::kMillisecond);

void BM_D2Build(benchmark::State& state) {
  const SampleSet& s = shapes()[0];
  D2Options o;
  o.parallel = false;
  for (auto _ : state) benchmark::DoNotOptimize(compute_d2(s, o));
}
BENCHMARK(BM_D2Build)->Unit(benchmark::kMillisecond);

void BM_D3Compare(benchmark::State& state) {
  const auto& sigs = d3_signatures();
  const Signature& a = sigs[0];
  const Signature& b = sigs[sigs.size() > 1 ? 1 : 0];
  for (auto _ : state) benchmark::DoNotOptimize(signature_similarity(a, b));
}
BENCHMARK(BM_D3Compare)->Unit(benchmark::kMicrosecond);

void BM_D3CompareFloat(benchmark::State& state) {
  static const HistogramPyramid a = compute_d3(shapes()[0]).pyramid;
  static const HistogramPyramid b = compute_d3(shapes()[shapes().size() > 1 ? 1 : 0]).pyramid;
  for (auto _ : state) benchmark::DoNotOptimize(pyramid_similarity(a, b));
}
BENCHMARK(BM_D3CompareFloat)->Unit(benchmark::kMicrosecond);

// The paper's library size in signatures, `sigs` over and over.
SignatureIndex index_of_1193(const std::vector<Signature>& sigs) {
  SignatureIndex index;
  for (int i = 0; i < 1193; ++i) index.add(sigs[static_cast<size_t>(i) % sigs.size()]);
  index.commit();
  return index;
}

void BM_D3Scan1193(benchmark::State& state) {
  const auto& sigs = d3_signatures();
  const SignatureIndex index = index_of_1193(sigs);
  std::vector<float> out(1193);
  for (auto _ : state) {
    index.scan(sigs[0], out.data());
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["models"] = index.size();
  state.counters["index_MB"] = static_cast<double>(index.memory_bytes()) / 1e6;
}
BENCHMARK(BM_D3Scan1193)->Unit(benchmark::kMillisecond);

void BM_D2Scan1193(benchmark::State& state) {
  std::vector<Signature> sigs;
  for (const SampleSet& s : shapes()) sigs.push_back(d2_signature(s));
  const SignatureIndex index = index_of_1193(sigs);
  std::vector<float> out(1193);
  for (auto _ : state) {
    index.scan(sigs[0], out.data());
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_D2Scan1193)->Unit(benchmark::kMicrosecond);

void BM_BlobRoundTrip(benchmark::State& state) {
  const auto& sigs = d3_signatures();
  double occupancy = 0, bytes = 0;
  for (const Signature& s : sigs) {
    size_t nz = 0;
    for (size_t i = 0; i < s.level_size(0); ++i) nz += s.data()[i] != 0;
    occupancy += static_cast<double>(nz) / static_cast<double>(s.level_size(0));
    bytes += static_cast<double>(s.to_bytes().size());
  }
  for (auto _ : state) benchmark::DoNotOptimize(Signature::from_bytes(sigs[0].to_bytes()));
  state.counters["level0_occupancy"] = occupancy / static_cast<double>(sigs.size());
  state.counters["blob_bytes"] = bytes / static_cast<double>(sigs.size());
  state.counters["shapes"] = static_cast<double>(sigs.size());
}
BENCHMARK(BM_BlobRoundTrip)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace inspire

BENCHMARK_MAIN();
