#include "search/correspondence_rerank.h"

namespace inspire::correspondence_internal {

RerankPlan make_rerank_plan(const LocalSignatures& q, Isa isa) {
  RerankPlan p;
  const LocalSignatures::Layout& L = q.layout();
  const std::size_t fine = static_cast<std::size_t>(L.spin_bins) * L.spin_bins;
  const std::size_t l1 = fine + fine / 4;
  constexpr float Q = LocalSignatures::kQuant;
  p.fine = fine;
  p.l1 = l1;
  p.spin = q.spin_padded();
  p.stride = q.stride();
  p.w0 = q.weights()[0];
  p.w1 = l1 <= p.spin ? q.weights()[fine] : 0;
  p.spin_top = Q * static_cast<float>(q.spin_weight_top());
  p.spin_den = Q * static_cast<float>(q.spin_weight_total());
  p.hist_top = Q * static_cast<float>(q.hist_weight_top());
  p.hist_den = Q * static_cast<float>(q.hist_weight_total());
  // Ranges of whole vectors of 32 values (true at the default 32 x 32 spin images), a second
  // level present with a positive weight.
  p.ok = isa != Isa::kScalar && L.spin_bins >= 8 && fine % 32 == 0 && (l1 - fine) % 32 == 0 && p.w1 > 0;
  return p;
}

}  // namespace inspire::correspondence_internal
