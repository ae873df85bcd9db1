// Correspondence scores of a library model's samples against a query (BRIEF.md online step 4):
// score(p) = max over query samples q of cor(p, q), cor = sim(spin) * sim(SDF-distance)
// (descriptors/local_signature.h).
//
// Paper: Chaudhuri & Koltun 2010, section 3.2 ("Efficiency"): all pairs is quadratic, so the
// paper finds the best q with kernelized locality-sensitive hashing (Kulis & Grauman 2009),
// reporting the exact nearest neighbour 84% of the time with 6% error. Here instead:
//  1. An explicit approximate feature map of each part's pyramid-match kernel: the square roots
//     of all pyramid levels, weighted like the pyramid match (their inner product is a
//     pyramid-weighted Bhattacharyya coefficient, a tight proxy of histogram intersection:
//     min(a, b) <= sqrt(a b)), projected onto the principal subspace of the *query's* features
//     (plus their mean). For a fixed library sample p this ranks the query samples almost
//     exactly as the full inner products do, because only the component of p inside the span
//     of the query's features matters.
//  2. For every library sample, both parts' approximate kernels against every query sample with
//     one register-blocked matrix product (AVX-512 / AVX2 / scalar, picked at run time), their
//     product, and the `candidates` best query samples.
//  3. The exact cor(p, q) on those candidates; the best is the answer.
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

struct CorrespondenceIndexOptions {
  int candidates = 32;     // query samples kept per library sample by the approximate scan (k)
  int spin_dims = 40;      // principal components of the spin-image feature map (<= 63)
  int hist_dims = 20;      // principal components of the SDF-distance feature map (<= 63)
  int feature_order = 1;   // 0: square roots (Hellinger); 1: homogeneous kernel map of the
                           // intersection kernel with one frequency (3 features per bin)
  float feature_period = 1.0f;  // sampling period L of the homogeneous kernel map
  int feature_levels = 0;  // pyramid levels in the feature map, finest first (0: all)
  int fit_samples = 1024;  // query samples used to fit the principal subspace (<= 0: all)
  std::uint64_t seed = 1;  // which query samples fit the subspace (reproducible)
  bool int8_scan = true;   // 8-bit coordinates in the scan where the CPU has AVX-512 VNNI
                           // (4x the products per instruction; else the float scan)
  int threads = 1;         // build and match threads (0: TBB default, 1: calling thread)
};

// Work done by one match() call (for benchmarks and the evaluation).
struct CorrespondenceStats {
  double project_ms = 0;  // library features onto the query's subspace
  double scan_ms = 0;     // approximate kernels of all pairs + candidate selection
  double rerank_ms = 0;   // exact re-rank of the candidates
  long long exact_pairs = 0;  // exact cor evaluations
};

// Build once per query, match many library models. Owns a copy of the query's signatures and
// its projected features; match() is const and safe to call from several threads at once.
class CorrespondenceIndex {
 public:
  // Throws InputError for bad options (candidates < 1, dims < 1). An empty query gives an index
  // whose match() returns score 0 and best_match -1 for every sample.
  explicit CorrespondenceIndex(LocalSignatures query, const CorrespondenceIndexOptions& options = {});
  ~CorrespondenceIndex();
  CorrespondenceIndex(CorrespondenceIndex&&) noexcept;
  CorrespondenceIndex& operator=(CorrespondenceIndex&&) noexcept;
  CorrespondenceIndex(const CorrespondenceIndex&) = delete;
  CorrespondenceIndex& operator=(const CorrespondenceIndex&) = delete;

  const LocalSignatures& query() const;
  const CorrespondenceIndexOptions& options() const;

  // Approximate correspondence scores of every sample of `model` (its best query sample is the
  // exact best among the approximate candidates, its score that exact cor). Throws InputError
  // when `model` is not compatible with the query.
  CorrespondenceResult match(const LocalSignatures& model, CorrespondenceStats* stats = nullptr) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace inspire
