// Correspondence scores of a library model's samples against a query (BRIEF.md online step 4):
// score(p) = max over query samples q of cor(p, q), cor = sim(spin) * sim(SDF-distance)
// (descriptors/local_signature.h).
//
// Paper: Chaudhuri & Koltun 2010, section 3.2 ("Efficiency"): all pairs is quadratic, so the
// paper finds the best q with kernelized locality-sensitive hashing (Kulis & Grauman 2009),
// reporting the exact nearest neighbour 84% of the time with 6% error. Here instead, an
// approximate search with an exact re-rank:
//  1. An explicit feature map of each part's pyramid-match kernel: every stored value of every
//     pyramid level goes through the homogeneous kernel map of the intersection kernel
//     (Vedaldi & Zisserman 2012; 2 frequencies, 5 features per value), weighted like the
//     pyramid match, so that an inner product of two feature vectors approximates the part's
//     similarity. The features are projected onto the principal subspace of the *query's*
//     features (plus their mean): for a fixed library sample p this keeps the inner products
//     with every query sample, since only p's component inside the span of the query's
//     features meets them.
//  2. For every library sample, both parts' approximate kernels against every query sample in
//     one register-blocked matrix product (8-bit AVX-512 VNNI; else float AVX-512 / AVX2 /
//     scalar, picked at run time), their product, and the `candidates` best query samples.
//  3. The exact cor(p, q) of those candidates; the best is the answer, so every returned score
//     is an exact cor and never above the exact maximum. A candidate whose upper bound (its
//     SDF-distance part and coarse spin levels, the finest spin level bounded by the next one)
//     is below the best so far is dismissed without reading its finest level; this changes no
//     result.
// Measured against exact all-pairs on real LPSB pairs by eval/correspondence_eval.h.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "descriptors/local_signature.h"

namespace inspire {

struct CorrespondenceResult {
  std::vector<float> score;     // per library-model sample: max over query samples of cor(p, q), in [0, 1]
  std::vector<int> best_match;  // per library-model sample: the query sample attaining it (-1: empty query)
};

// Exact all pairs, O(N M) pyramid matches (SIMD, blocked for cache). `threads` as in
// LocalSignatureOptions (0: TBB default, 1: calling thread). Ties go to the lowest query index.
// Throws InputError when the two signature sets are not compatible.
CorrespondenceResult correspondence_exact(const LocalSignatures& model, const LocalSignatures& query, int threads = 1);

// Highest instruction set the approximate search may use (lower ones are there for old CPUs and
// for tests that compare the paths); the CPU's own support caps it.
enum class CorrespondenceSimd : std::uint8_t { kAuto, kAvx2, kScalar };

// What the dimensions, period and fit-sample count were measured at:
// docs/experiments/correspondence.md.
struct CorrespondenceIndexOptions {
  int candidates = 24;     // query samples kept per library sample by the approximate scan and
                           // re-ranked exactly (k)
  int rerank_min = 24;     // candidates always re-ranked exactly (best first by the approximation)
  float rerank_margin = -1;  // past rerank_min, stop re-ranking at the first candidate whose
                             // approximate value is this far below the exact best so far
                             // (< 0: re-rank all `candidates`)
  int spin_dims = 47;      // principal components of the spin-image feature map (fast path <= 63)
  int hist_dims = 47;      // principal components of the SDF-distance feature map (fast path <= 63)
  int feature_order = 2;   // frequencies of the homogeneous kernel map (0: square roots, i.e.
                           // Hellinger; n: 2n + 1 features per histogram value); at most 3
  float feature_period = 1.0f;  // sampling period L of the homogeneous kernel map
  int fit_samples = 1024;  // query samples that fit the principal subspaces (<= 0: all)
  std::uint64_t seed = 1;  // which query samples fit the subspace (reproducible)
  bool int8_scan = true;   // 8-bit coordinates in the scan where the CPU has AVX-512 VNNI
                           // (4x the products per instruction; else the float scan)
  bool bf16_projection = true;  // bfloat16 products in the library-side projection where the CPU
                                // has AVX-512 BF16 (half the instructions; else float)
  CorrespondenceSimd simd = CorrespondenceSimd::kAuto;  // instruction set cap (kAuto: the best available)
  int threads = 1;         // build and match threads (0: TBB default, 1: calling thread)
  int build_threads = -1;  // threads of the build alone (-1: as `threads`); the build's two
                           // part subspaces are computed at once when this is not 1
};

// Work done by one match() call (for benchmarks and the evaluation), CPU time of the threads
// that did it.
struct CorrespondenceStats {
  double project_ms = 0;      // library features onto the query's subspaces
  double scan_ms = 0;         // approximate kernels of all pairs + candidate selection
  double rerank_ms = 0;       // exact re-rank of the candidates
  long long exact_pairs = 0;  // candidates re-ranked exactly (evaluated, or dismissed by an exact bound)
};

// Build once per query, match many library models. Owns a copy of the query's signatures and
// its projected features; match() is const and safe to call from several threads at once.
class CorrespondenceIndex {
 public:
  // Throws InputError for bad options (candidates < 1, dims < 1, feature_order outside [0, 3],
  // feature_period <= 0, threads < 0). An empty query gives an index whose match() returns
  // score 0 and best_match -1 for every sample.
  explicit CorrespondenceIndex(LocalSignatures query, const CorrespondenceIndexOptions& options = {});
  // The same for `query` placed in `basis`'s principal subspaces (fitted to another query, e.g.
  // the same shape at another scale) instead of subspaces fitted anew: only the mean feature,
  // the query's coordinates and the re-rank tables are made, a fraction of the build. Options
  // are basis's. The approximation is the poorer the more the two queries' features differ; every
  // returned score stays an exact cor. A basis with no samples gives a fresh build. Throws
  // InputError when `query` and basis's query were computed with other settings.
  CorrespondenceIndex(LocalSignatures query, const CorrespondenceIndex& basis);
  ~CorrespondenceIndex();
  CorrespondenceIndex(CorrespondenceIndex&&) noexcept;
  CorrespondenceIndex& operator=(CorrespondenceIndex&&) noexcept;
  CorrespondenceIndex(const CorrespondenceIndex&) = delete;
  CorrespondenceIndex& operator=(const CorrespondenceIndex&) = delete;

  const LocalSignatures& query() const;
  const CorrespondenceIndexOptions& options() const;

  // Approximate correspondence scores of every sample of `model`: its best query sample is the
  // exact best among the approximate candidates and its score that exact cor (<= the exact
  // maximum; ties go to the lowest query index). Throws InputError when `model` is not
  // compatible with the query.
  CorrespondenceResult match(const LocalSignatures& model, CorrespondenceStats* stats = nullptr) const;

 private:
  struct Impl;
  void finish_build();  // locality order, re-rank plan and scan tables, once the subspaces are set
  std::unique_ptr<Impl> impl_;
};

}  // namespace inspire
