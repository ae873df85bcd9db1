// Internal to search/correspondence (not a public API): the exact re-rank of the approximate
// search's candidates (correspondence.h, step 3), with a bound.
//
// The finest spin level (spin_bins^2 values, 60% of a row) is read last, and only when the pair
// can still beat the best so far: its intersection is at most the next level's (a sum of minima
// never exceeds the minimum of the sums), so the hist part, the coarser spin levels and that
// bound give an upper bound of cor; a pair whose bound is below the best is skipped. Every
// integer sum is the one signature_similarity computes and the float formula is the same, so a
// pair that is evaluated gets the identical cor, and the result of the re-rank is exactly that
// of evaluating every candidate. Measured on the 64 LPSB pairs of `inspire eval
// correspondence`: 62% of the candidates are dismissed by the bound, and with the next
// candidates' rows prefetched the re-rank takes 17% less CPU time.
//
// Pure functions of their arguments; safe from any thread.
#pragma once

#include <cstdint>

#include "descriptors/local_signature.h"
#include "search/correspondence_kernels.h"

namespace inspire::correspondence_internal {

// The plan for query signatures `q` re-ranked with the kernels of `isa` (plan.ok false: the
// layout or the instruction set does not suit the bounded kernels; use correspondence()).
RerankPlan make_rerank_plan(const LocalSignatures& q, Isa isa);

// Candidate rows are scattered over the query's 10 MB of signatures: the part the bound reads
// is requested a few candidates ahead (the whole row: the re-rank took 20% longer).
constexpr int kPrefetchAhead = 2;
inline void prefetch_bound_region(const RerankPlan& p, const std::uint16_t* row) {
  const char* b = reinterpret_cast<const char*>(row + p.fine);
  const char* e = reinterpret_cast<const char*>(row + p.stride);
  for (; b < e; b += 64) __builtin_prefetch(b);
}

// cor of model row a and query row b when it can reach `best` (else a value below `best`, not the
// cor): the identical float of correspondence() whenever the pair is evaluated in full. `avx512`:
// the AVX-512 kernels, else the AVX2 ones (plan.ok implies one of them).
inline float bounded_cor(const RerankPlan& p, bool avx512, const std::uint16_t* a, const std::uint16_t* b,
                         const std::int16_t* w, float best) {
  const BoundSums s = avx512 ? bound_sums_avx512(a, b, w, p) : bound_sums_avx2(a, b, w, p);
  const float hist = (static_cast<float>(s.hist) + p.hist_top) / p.hist_den;
  // Sum of minima of the second level times the finest level's weight bounds the finest level.
  const std::int32_t fine_bound = s.level1 / p.w1 * p.w0;
  const float spin_ub = (static_cast<float>(fine_bound + s.level1 + s.coarse) + p.spin_top) / p.spin_den;
  if (spin_ub * hist < best) return spin_ub * hist;  // float rounding is monotone: cor <= this < best
  const std::int32_t fine = avx512 ? fine_sum_avx512(a, b, w, p) : fine_sum_avx2(a, b, w, p);
  const float spin = (static_cast<float>(fine + s.level1 + s.coarse) + p.spin_top) / p.spin_den;
  return spin * hist;
}

// Exact best of model row i over the query rows js[0, count), into (best, best_j); ties to the
// lowest query index.
inline void best_of(const LocalSignatures& model, int i, const LocalSignatures& query, const int* js, int count,
                    float& best, int& best_j) {
  for (int c = 0; c < count; ++c) {
    const int j = js[c];
    const float v = correspondence(model, i, query, j);
    if (v > best || (v == best && j < best_j)) {
      best = v;
      best_j = j;
    }
  }
}

}  // namespace inspire::correspondence_internal
