#include "segmentation/symmetry.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <map>

#include "geometry/knn.h"
#include "segmentation/convexity_merge.h"

namespace inspire {

namespace {

float mean_nn_distance(const KnnIndex& index) {
  std::vector<float> d2;
  index.knn_self(1, &d2);
  double s = 0;
  int c = 0;
  for (float v : d2)
    if (std::isfinite(v)) {
      s += std::sqrt(v);
      ++c;
    }
  return c ? static_cast<float>(s / c) : 0.0f;
}

// The nearest sample to q when it lies within max_dist (the callers drop farther matches), else
// index -1. `hint` is the match of the same sample under the previous plane (-1: none) and is
// updated: the planes of successive refinements are close, so the previous match bounds the
// search, and so does max_dist (the same accepted matches; far fewer tree visits, most of all
// for the wrong candidate planes, whose reflections match little).
KnnHit nearest_hinted(const KnnIndex& index, const Vec3& q, float max_dist, int& hint) {
  float bound = static_cast<float>(static_cast<double>(max_dist) * max_dist * (1.0 + 1e-5)) + 1e-30f;
  if (hint >= 0) bound = std::min(bound, index.bound_to(q.data(), hint));
  KnnHit h = index.nearest_below(q.data(), bound);
  if (h.index >= 0 && !(h.dist2 <= max_dist * max_dist)) h.index = -1;
  hint = h.index;
  return h;
}

float score_plane(const SampleSet& s, const std::vector<int>& subset, const KnnIndex& index, const SymmetryPlane& pl,
                  float dist, float sdf_tol, std::vector<int>& hints) {
  const bool sdf = static_cast<int>(s.sdf.size()) == s.size();
  int good = 0;
  for (size_t k = 0; k < subset.size(); ++k) {
    const int i = subset[k];
    const Vec3 q = pl.reflect(s.P.row(i).transpose());
    const KnnHit h = nearest_hinted(index, q, dist, hints[k]);
    if (h.index < 0) continue;
    if (sdf && std::abs(s.sdf[static_cast<size_t>(i)] - s.sdf[static_cast<size_t>(h.index)]) > sdf_tol) continue;
    ++good;
  }
  return subset.empty() ? 0.0f : static_cast<float>(good) / static_cast<float>(subset.size());
}

}  // namespace

namespace {

// Candidate plane normals: the principal axes of the samples about `c`, and the coordinate axes
// that are not (nearly) one of them.
std::vector<Vec3> candidate_normals(const SampleSet& samples, const Vec3& c) {
  Eigen::Matrix3f cov = Eigen::Matrix3f::Zero();
  for (int i = 0; i < samples.size(); ++i) {
    const Vec3 d = samples.P.row(i).transpose() - c;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> eig(cov);
  std::vector<Vec3> cands;
  for (int k = 0; k < 3; ++k) cands.push_back(eig.eigenvectors().col(k).normalized());
  for (int k = 0; k < 3; ++k) {
    const Vec3 ax = Vec3::Unit(k);
    bool dup = false;
    for (const auto& v : cands) dup = dup || std::abs(v.dot(ax)) > 0.985f;
    if (!dup) cands.push_back(ax);
  }
  return cands;
}

// One refinement of `pl` from the matches of the reflected subsample `sub` (within 2 x dist):
// the normal from the match offsets, then the offset re-centred with it. False when there are
// too few matches or the normal would jump (the matches were wrong); `pl` is then unchanged.
bool refine_step(const SampleSet& samples, const KnnIndex& index, const std::vector<int>& sub, std::vector<int>& hints,
                 float dist, SymmetryPlane& pl) {
  Eigen::Vector3d nsum = Eigen::Vector3d::Zero();
  double osum = 0;
  int cnt = 0;
  const float loose = 2.0f * dist;
  for (size_t k = 0; k < sub.size(); ++k) {
    const Vec3 p = samples.P.row(sub[k]).transpose();
    const Vec3 q = pl.reflect(p);
    const KnnHit h = nearest_hinted(index, q, loose, hints[k]);
    if (h.index < 0) continue;
    const Vec3 m = samples.P.row(h.index).transpose();
    Vec3 d = p - m;  // ideally along the normal
    osum += pl.normal.dot(0.5f * (p + m));
    ++cnt;
    if (d.norm() > 2.0f * dist) {
      if (d.dot(pl.normal) < 0) d = -d;
      nsum += d.normalized().cast<double>();
    }
  }
  if (cnt < static_cast<int>(sub.size()) / 10) return false;
  if (nsum.norm() > 0) {
    const Vec3 nn = nsum.normalized().cast<float>();
    // Keep refinements small: a jump means the matches were wrong.
    if (nn.dot(pl.normal) < 0.9f) return false;
    pl.normal = nn;
  }
  pl.offset = static_cast<float>(osum / cnt);
  // Re-centre the offset with the updated normal.
  double o2 = 0;
  int c2 = 0;
  for (size_t k = 0; k < sub.size(); ++k) {
    const Vec3 p = samples.P.row(sub[k]).transpose();
    const KnnHit h = nearest_hinted(index, pl.reflect(p), loose, hints[k]);
    if (h.index < 0) continue;
    o2 += pl.normal.dot(0.5f * (p + samples.P.row(h.index).transpose()));
    ++c2;
  }
  if (c2 > 0) pl.offset = static_cast<float>(o2 / c2);
  return true;
}

}  // namespace

SymmetryPlane detect_symmetry(const SampleSet& samples, const SymmetryOptions& options) {
  SymmetryPlane best;
  const int n = samples.size();
  if (n < 8) return best;
  const KnnIndex index(samples.P);
  const float spacing = mean_nn_distance(index);
  const float dist = std::max(options.match_dist, 1.5f * spacing);
  const Vec3 c = samples.P.colwise().mean().transpose();
  // Plane fitting and scoring run on an even subsample (the score is a share; 1000 samples
  // estimate it to about +-0.015), matching against all samples.
  std::vector<int> sub;
  const int step = std::max(1, n / options.max_points);
  for (int i = 0; i < n; i += step) sub.push_back(i);
  std::vector<int> hints(sub.size());
  for (const Vec3& n0 : candidate_normals(samples, c)) {
    if (!n0.allFinite()) continue;
    std::fill(hints.begin(), hints.end(), -1);
    SymmetryPlane pl;
    pl.normal = n0;
    pl.offset = n0.dot(c);
    for (int it = 0; it < options.refine_iterations; ++it) {
      const Vec3 prev_normal = pl.normal;
      const float prev_offset = pl.offset;
      if (!refine_step(samples, index, sub, hints, dist, pl)) break;
      // Converged: another refinement would find about the same matches and plane (not in the
      // first version; with it and the quickhull of convex_hull.cpp, 302 of the 304 LPSB models
      // segment exactly as before, two Mech models change, both for the better).
      if ((pl.normal - prev_normal).norm() < options.converged && std::abs(pl.offset - prev_offset) < options.converged) break;
    }
    pl.score = score_plane(samples, sub, index, pl, dist, options.sdf_tolerance, hints);
    if (pl.score > best.score) best = pl;
  }
  // Canonical orientation: the normal's largest component positive.
  int k = 0;
  best.normal.cwiseAbs().maxCoeff(&k);
  if (best.normal[k] < 0) {
    best.normal = -best.normal;
    best.offset = -best.offset;
  }
  best.found = best.score >= options.min_score;
  return best;
}

std::vector<int> mirror_partners(const SampleSet& samples, const SymmetryPlane& plane, float max_dist) {
  const int n = samples.size();
  std::vector<int> out(static_cast<size_t>(n), -1);
  if (n == 0) return out;
  const KnnIndex index(samples.P);
  for (int i = 0; i < n; ++i) {
    const Vec3 q = plane.reflect(samples.P.row(i).transpose());
    int none = -1;
    const KnnHit h = nearest_hinted(index, q, max_dist, none);
    if (h.index >= 0) out[static_cast<size_t>(i)] = h.index;
  }
  return out;
}

std::vector<int> symmetrize_labels(const SampleSet& samples, const SampleGraph& graph, const std::vector<int>& labels_in,
                                   const SymmetryPlane& plane, const std::vector<int>& partners, float plane_band) {
  const int n = samples.size();
  std::vector<int> labels = labels_in;
  const int L = compact_labels(labels);
  if (n == 0 || static_cast<int>(partners.size()) != n) return labels;
  std::vector<float> sd(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) sd[static_cast<size_t>(i)] = plane.signed_distance(samples.P.row(i).transpose());
  // A segment is its own mirror image (a part crossing the plane) when most of its samples'
  // mirror partners lie in it too; otherwise its mirror image is a distinct segment.
  std::vector<int> self_hits(static_cast<size_t>(L), 0), with_partner(static_cast<size_t>(L), 0);
  for (int i = 0; i < n; ++i) {
    const int p = partners[static_cast<size_t>(i)];
    if (p < 0) continue;
    const int l = labels[static_cast<size_t>(i)];
    ++with_partner[static_cast<size_t>(l)];
    if (labels[static_cast<size_t>(p)] == l) ++self_hits[static_cast<size_t>(l)];
  }
  std::vector<char> self_mirror(static_cast<size_t>(L), 0);
  for (int l = 0; l < L; ++l)
    self_mirror[static_cast<size_t>(l)] = with_partner[static_cast<size_t>(l)] > 0 &&
                                          2 * self_hits[static_cast<size_t>(l)] >= with_partner[static_cast<size_t>(l)];
  (void)plane_band;
  std::vector<int> out(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const int l = labels[static_cast<size_t>(i)];
    if (sd[static_cast<size_t>(i)] >= 0) {
      out[static_cast<size_t>(i)] = l;
      continue;
    }
    const int p = partners[static_cast<size_t>(i)];
    if (p >= 0 && sd[static_cast<size_t>(p)] >= 0) {
      const int lp = labels[static_cast<size_t>(p)];
      out[static_cast<size_t>(i)] = self_mirror[static_cast<size_t>(lp)] ? lp : lp + L;
    } else {
      out[static_cast<size_t>(i)] = l + 2 * L;  // unmatched: keep its own segment
    }
  }
  // A segment cut by the plane itself (its two halves labelled l and its mirror copy l + L) is
  // one part crossing the plane: when the halves are joined by many graph edges across the
  // plane (a cross-section, not a touch), they become one segment again.
  {
    std::vector<int> size(static_cast<size_t>(L), 0), across(static_cast<size_t>(L), 0);
    for (int i = 0; i < n; ++i)
      if (out[static_cast<size_t>(i)] < L) ++size[static_cast<size_t>(out[static_cast<size_t>(i)])];
    for (const auto& e : graph.edges) {
      const int a = out[static_cast<size_t>(e.a)], b = out[static_cast<size_t>(e.b)];
      if (a < L && b == a + L) ++across[static_cast<size_t>(a)];
      if (b < L && a == b + L) ++across[static_cast<size_t>(b)];
    }
    for (int i = 0; i < n; ++i) {
      const int l = out[static_cast<size_t>(i)];
      if (l >= L && l < 2 * L) {
        const int src = l - L;
        if (across[static_cast<size_t>(src)] >= std::max(4, size[static_cast<size_t>(src)] / 25)) out[static_cast<size_t>(i)] = src;
      }
    }
  }
  int count = 0;
  out = label_components(graph, out, &count);
  absorb_small_clusters(graph, out, 4);
  return out;
}

}  // namespace inspire
