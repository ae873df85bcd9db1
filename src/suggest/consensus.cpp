#include "suggest/consensus.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.h"
#include "descriptors/local_signature.h"
#include "search/correspondence.h"

namespace inspire {

ConsensusSamples consensus_samples(const LocalSignatures& local, const std::vector<int>& segment, int num_segments, int stride) {
  if (static_cast<int>(segment.size()) != local.size())
    throw InputError("consensus: " + std::to_string(segment.size()) + " segment labels for " + std::to_string(local.size()) +
                     " local signatures");
  stride = std::max(1, stride);
  ConsensusSamples c;
  c.num_segments = num_segments;
  const int n = (local.size() + stride - 1) / stride;
  c.local = LocalSignatures(local.layout(), n);
  c.segment.reserve(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    const int i = k * stride;
    std::copy(local.row(i), local.row(i) + local.stride(), c.local.mutable_row(k));
    c.segment.push_back(segment[static_cast<std::size_t>(i)]);
  }
  return c;
}

namespace {

// A's best matches in B (score and index per A sample) tallied by segment.
SegmentAffinity tally(const ConsensusSamples& a, const ConsensusSamples& b, const std::vector<float>& score,
                      const std::vector<int>& best) {
  SegmentAffinity r;
  r.rows = std::max(0, a.num_segments);
  r.cols = std::max(0, b.num_segments) + 1;
  r.share.assign(static_cast<std::size_t>(r.rows) * static_cast<std::size_t>(r.cols), 0.0f);
  if (score.empty()) return r;
  double total = 0;
  for (std::size_t i = 0; i < score.size(); ++i) {
    total += score[i];
    const int s = a.segment[i];
    const int j = best[i];
    if (s < 0 || s >= r.rows || j < 0) continue;
    int t = b.segment[static_cast<std::size_t>(j)];
    if (t < 0 || t >= r.cols - 1) t = r.cols - 1;
    r.share[static_cast<std::size_t>(s) * static_cast<std::size_t>(r.cols) + static_cast<std::size_t>(t)] += score[i];
  }
  r.agreement = static_cast<float>(total / static_cast<double>(score.size()));
  for (int s = 0; s < r.rows; ++s) {
    float* row = r.share.data() + static_cast<std::size_t>(s) * static_cast<std::size_t>(r.cols);
    float sum = 0;
    for (int t = 0; t < r.cols; ++t) sum += row[t];
    if (sum > 0)
      for (int t = 0; t < r.cols; ++t) row[t] /= sum;
  }
  return r;
}

}  // namespace

SegmentAffinity segment_affinity(const ConsensusSamples& a, const ConsensusSamples& b) {
  if (a.local.empty() || b.local.empty()) return tally(a, b, {}, {});
  const CorrespondenceResult cr = correspondence_exact(a.local, b.local, 1);
  return tally(a, b, cr.score, cr.best_match);
}

SegmentAffinityPair segment_affinities(const ConsensusSamples& a, const ConsensusSamples& b) {
  if (a.local.empty() || b.local.empty()) return {tally(a, b, {}, {}), tally(b, a, {}, {})};
  if (!a.local.compatible(b.local))
    throw InputError("consensus: the two models' local signatures were computed with different settings; re-index the library");
  const int n = a.local.size(), m = b.local.size();
  std::vector<float> row_score(static_cast<std::size_t>(n), -1.0f), col_score(static_cast<std::size_t>(m), -1.0f);
  std::vector<int> row_best(static_cast<std::size_t>(n), -1), col_best(static_cast<std::size_t>(m), -1);
  // Blocks of B rows stay in cache while every A row passes over them. Both indices increase in
  // their loops, so strict > keeps the lowest index on ties, as correspondence_exact does.
  constexpr int kBlock = 128;
  for (int j0 = 0; j0 < m; j0 += kBlock) {
    const int j1 = std::min(m, j0 + kBlock);
    for (int i = 0; i < n; ++i) {
      float& best = row_score[static_cast<std::size_t>(i)];
      int& bj = row_best[static_cast<std::size_t>(i)];
      for (int j = j0; j < j1; ++j) {
        const float v = correspondence(a.local, i, b.local, j);
        if (v > best) {
          best = v;
          bj = j;
        }
        if (v > col_score[static_cast<std::size_t>(j)]) {
          col_score[static_cast<std::size_t>(j)] = v;
          col_best[static_cast<std::size_t>(j)] = i;
        }
      }
    }
  }
  return {tally(a, b, row_score, row_best), tally(b, a, col_score, col_best)};
}

SegmentAffinity shape_weighted(const SegmentAffinity& affinity, const std::vector<Signature>& shapes_a,
                               const std::vector<Signature>& shapes_b, float power) {
  SegmentAffinity r = affinity;
  if (static_cast<int>(shapes_a.size()) != r.rows || static_cast<int>(shapes_b.size()) + 1 != r.cols || !(power > 0)) return r;
  for (int s = 0; s < r.rows; ++s) {
    float* row = r.share.data() + static_cast<std::size_t>(s) * static_cast<std::size_t>(r.cols);
    const Signature& sa = shapes_a[static_cast<std::size_t>(s)];
    float sum = 0;
    for (int t = 0; t < r.cols; ++t) {
      if (t + 1 < r.cols && row[t] > 0) {
        const Signature& sb = shapes_b[static_cast<std::size_t>(t)];
        const float sim = !sa.empty() && !sb.empty() && sa.compatible(sb) ? signature_similarity(sa, sb) : 0.5f;
        row[t] *= std::pow(std::max(sim, 1e-3f), power);
      }
      sum += row[t];
    }
    if (sum > 0)
      for (int t = 0; t < r.cols; ++t) row[t] /= sum;
  }
  return r;
}

std::vector<std::vector<float>> consensus_novelty(const std::vector<std::vector<float>>& novelty,
                                                  const std::function<const SegmentAffinity*(int a, int b)>& affinity,
                                                  const ConsensusOptions& o) {
  std::vector<std::vector<float>> out = novelty;
  if (o.weight <= 0) return out;
  const int k = static_cast<int>(novelty.size());
  for (int a = 0; a < k; ++a) {
    const std::size_t rows = novelty[static_cast<std::size_t>(a)].size();
    std::vector<double> sum(rows, 0.0), weight(rows, 0.0);
    int partners = 0;
    for (int b = 0; b < k; ++b) {
      if (a == b) continue;
      const SegmentAffinity* af = affinity(a, b);
      const std::vector<float>& nb = novelty[static_cast<std::size_t>(b)];
      if (!af || af->rows != static_cast<int>(rows) || af->cols != static_cast<int>(nb.size()) + 1) continue;
      if (af->agreement < o.min_agreement) continue;
      ++partners;
      const double w = std::pow(static_cast<double>(af->agreement), static_cast<double>(o.agreement_power));
      if (!(w > 0)) continue;
      for (std::size_t s = 0; s < rows; ++s) {
        double v = 0, seen = 0;
        for (int t = 0; t < af->cols; ++t) {
          const float x = af->at(static_cast<int>(s), t);
          seen += x;
          if (t + 1 < af->cols) v += x * nb[static_cast<std::size_t>(t)];  // B's samples outside any segment: novelty 0
        }
        if (seen <= 0) continue;
        sum[s] += w * v;
        weight[s] += w;
      }
    }
    if (partners < o.min_partners) continue;  // too few models of its kind to agree on anything
    for (std::size_t s = 0; s < rows; ++s)
      if (weight[s] > 0)
        out[static_cast<std::size_t>(a)][s] = (1.0f - o.weight) * novelty[static_cast<std::size_t>(a)][s] +
                                              o.weight * static_cast<float>(sum[s] / weight[s]);
  }
  return out;
}

}  // namespace inspire
