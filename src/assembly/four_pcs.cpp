#include "assembly/four_pcs.h"

#include <Eigen/SVD>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>

#include "assembly/similarity.h"
#include "geometry/knn.h"

namespace inspire {

Eigen::Matrix4f fit_similarity(const MatX3f& src, const MatX3f& dst, bool allow_scale, const std::vector<float>* weights) {
  const Eigen::Index n = std::min(src.rows(), dst.rows());
  if (n < 3) return Eigen::Matrix4f::Identity();
  double wsum = 0;
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), md = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    const double w = weights ? (*weights)[static_cast<std::size_t>(i)] : 1.0;
    wsum += w;
    ms += w * src.row(i).transpose().cast<double>();
    md += w * dst.row(i).transpose().cast<double>();
  }
  if (!(wsum > 0)) return Eigen::Matrix4f::Identity();
  ms /= wsum;
  md /= wsum;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double var = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double w = weights ? (*weights)[static_cast<std::size_t>(i)] : 1.0;
    const Eigen::Vector3d a = src.row(i).transpose().cast<double>() - ms;
    const Eigen::Vector3d b = dst.row(i).transpose().cast<double>() - md;
    cov += w * b * a.transpose();
    var += w * a.squaredNorm();
  }
  cov /= wsum;
  var /= wsum;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d d(1, 1, 1);
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) d(2) = -1;
  const Eigen::Matrix3d r = svd.matrixU() * d.asDiagonal() * svd.matrixV().transpose();
  double s = 1.0;
  if (allow_scale && var > 1e-18) s = (svd.singularValues().cwiseProduct(d)).sum() / var;
  if (!(s > 1e-9)) s = 1.0;
  const Eigen::Vector3d t = md - s * r * ms;
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  m.topLeftCorner<3, 3>() = (s * r).cast<float>();
  m.topRightCorner<3, 1>() = t.cast<float>();
  return m;
}

namespace {

using Clock = std::chrono::steady_clock;

struct Base {
  int idx[4];       // target points a, b, c, d: pairs (a, b) and (c, d)
  float r1, r2;     // e = a + r1 (b - a) = c + r2 (d - c)
  float d1, d2;     // |b - a|, |d - c|
  float cos_angle;  // between (b - a) and (d - c)
  float na1, na2;   // |cos| between normals of a, b and of c, d
};

// Closest points of lines a + t (b - a) and c + u (d - c): returns false when parallel.
bool line_params(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d, float& t, float& u, float& gap) {
  const Vec3 e1 = b - a, e2 = d - c, w = a - c;
  const float A = e1.dot(e1), B = e1.dot(e2), C = e2.dot(e2), D = e1.dot(w), E = e2.dot(w);
  const float den = A * C - B * B;
  if (den < 1e-9f * A * C) return false;
  t = (B * E - C * D) / den;
  u = (A * E - B * D) / den;
  gap = ((a + t * e1) - (c + u * e2)).norm();
  return true;
}

float abs_cos(const MatX3f& n, int i, int j) { return std::abs(n.row(i).dot(n.row(j))); }

// Draws a wide, nearly planar base from the target subset. Returns false when it fails.
bool draw_base(const MatX3f& P, const MatX3f& N, const std::vector<int>& pool, float width, float plane_tol,
               std::mt19937_64& rng, Base& base) {
  const int n = static_cast<int>(pool.size());
  std::uniform_int_distribution<int> pick(0, n - 1);
  for (int attempt = 0; attempt < 30; ++attempt) {
    const int a = pool[static_cast<std::size_t>(pick(rng))];
    // b: far from a, near the base width.
    int b = -1, c = -1;
    float best = -1;
    for (int k = 0; k < 24; ++k) {
      const int cand = pool[static_cast<std::size_t>(pick(rng))];
      const float dd = (P.row(cand) - P.row(a)).norm();
      const float score = -std::abs(dd - width);
      if (score > best && cand != a) best = score, b = cand;
    }
    if (b < 0) continue;
    // c: far from the line a-b.
    best = -1;
    const Vec3 pa = P.row(a), pb = P.row(b), ab = (pb - pa).normalized();
    for (int k = 0; k < 24; ++k) {
      const int cand = pool[static_cast<std::size_t>(pick(rng))];
      const Vec3 pc = P.row(cand);
      const Vec3 off = (pc - pa) - ab * ab.dot(pc - pa);
      const float dl = off.norm();
      const float score = std::min(dl, width) - 0.5f * std::max(0.0f, (pc - pa).norm() - width);
      if (score > best && cand != a && cand != b) best = score, c = cand;
    }
    if (c < 0) continue;
    const Vec3 pc = P.row(c);
    const Vec3 nrm = (pb - pa).cross(pc - pa);
    if (nrm.norm() < 1e-6f) continue;
    const Vec3 un = nrm.normalized();
    // d: near the plane of a, b, c, far from all three, forming a convex quadrilateral.
    int d = -1;
    float bestd = -1;
    int order = 0;
    for (int cand : pool) {
      if (cand == a || cand == b || cand == c) continue;
      const Vec3 pd = P.row(cand);
      if (std::abs(un.dot(pd - pa)) > plane_tol) continue;
      const float m = std::min({(pd - pa).norm(), (pd - pb).norm(), (pd - pc).norm()});
      if (m < 0.3f * width || m <= bestd) continue;
      // A pairing whose segments cross inside both.
      const Vec3 q[4] = {pa, pb, pc, pd};
      const int pairs[3][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}};
      for (int pi = 0; pi < 3; ++pi) {
        float t, u, gap;
        if (!line_params(q[pairs[pi][0]], q[pairs[pi][1]], q[pairs[pi][2]], q[pairs[pi][3]], t, u, gap)) continue;
        if (t > 0.1f && t < 0.9f && u > 0.1f && u < 0.9f) {
          bestd = m, d = cand, order = pi;
          break;
        }
      }
    }
    if (d < 0) continue;
    const int ids[4] = {a, b, c, d};
    const int pairs[3][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}};
    for (int k = 0; k < 4; ++k) base.idx[k] = ids[pairs[order][k]];
    const Vec3 A = P.row(base.idx[0]), B = P.row(base.idx[1]), C = P.row(base.idx[2]), D = P.row(base.idx[3]);
    float gap;
    line_params(A, B, C, D, base.r1, base.r2, gap);
    base.d1 = (B - A).norm();
    base.d2 = (D - C).norm();
    base.cos_angle = (B - A).normalized().dot((D - C).normalized());
    base.na1 = abs_cos(N, base.idx[0], base.idx[1]);
    base.na2 = abs_cos(N, base.idx[2], base.idx[3]);
    return true;
  }
  return false;
}

struct Scored {
  Eigen::Matrix4f T;
  float lcp;
};

bool same_pose(const Eigen::Matrix4f& a, const Eigen::Matrix4f& b, const Vec3& probe) {
  const float sa = std::cbrt(a.topLeftCorner<3, 3>().determinant());
  const float sb = std::cbrt(b.topLeftCorner<3, 3>().determinant());
  const float ang = rotation_angle_deg(a.topLeftCorner<3, 3>() / sa, b.topLeftCorner<3, 3>() / sb);
  const float dp = (transform_point(a, probe) - transform_point(b, probe)).norm();
  return ang < 10.0f && dp < 0.08f;
}

}  // namespace

FourPcsResult four_pcs(const MatX3f& S, const MatX3f& SN, const MatX3f& T, const MatX3f& TN,
                       const FourPcsOptions& o) {
  FourPcsResult res;
  if (S.rows() < 4 || T.rows() < 4 || SN.rows() != S.rows() || TN.rows() != T.rows()) return res;
  const auto t0 = Clock::now();
  std::mt19937_64 rng(o.seed);
  auto subset = [&](Eigen::Index n, int k) {
    std::vector<int> idx(static_cast<std::size_t>(n));
    std::iota(idx.begin(), idx.end(), 0);
    std::shuffle(idx.begin(), idx.end(), rng);
    if (static_cast<Eigen::Index>(k) < n) idx.resize(static_cast<std::size_t>(k));
    return idx;
  };
  const std::vector<int> spool = subset(S.rows(), o.source_points);
  const std::vector<int> tpool = subset(T.rows(), o.target_points);
  const std::vector<int> score_pool = subset(T.rows(), o.score_points);
  const KnnIndex sindex(S);

  // Shape extents and sampling density.
  const Vec3 tlo = T.colwise().minCoeff(), thi = T.colwise().maxCoeff();
  const float tdiam = (thi - tlo).norm();
  MatX3f SP(static_cast<Eigen::Index>(spool.size()), 3), SPN(static_cast<Eigen::Index>(spool.size()), 3);
  for (std::size_t i = 0; i < spool.size(); ++i) {
    SP.row(static_cast<Eigen::Index>(i)) = S.row(spool[i]);
    SPN.row(static_cast<Eigen::Index>(i)) = SN.row(spool[i]);
  }
  const KnnIndex spindex(SP);
  std::vector<float> nn;
  for (Eigen::Index i = 0; i < SP.rows(); ++i) {
    auto h = spindex.knn(SP.row(i).data(), 2);
    if (h.size() == 2) nn.push_back(std::sqrt(h[1].dist2));
  }
  std::sort(nn.begin(), nn.end());
  const float spacing = nn.empty() ? 0.05f : nn[nn.size() / 2];
  const float eps = std::max(spacing, 0.5f * o.delta);  // congruence tolerance, source units
  // The coarse pose from four sparse samples is only as good as their spacing: LCP is judged at
  // that tolerance (ICP then tightens it).
  const float lcp_delta = std::max(o.delta, eps);
  const float width = 0.6f * tdiam * std::sqrt(std::max(0.1f, o.overlap));
  const float cos_tol = std::cos(o.normal_tolerance_deg * 3.14159265f / 180.0f);
  const float log_w = eps / 0.08f;  // 8% relative length tolerance maps to eps

  std::vector<Scored> best;  // distinct poses, sorted by lcp
  auto consider = [&](const Eigen::Matrix4f& M, float lcp) {
    const Vec3 probe = 0.5f * (tlo + thi);
    const Eigen::Matrix4f inv = M.inverse();
    for (auto& b : best)
      if (same_pose(b.T.inverse(), inv, probe)) {
        if (lcp > b.lcp) b = {M, lcp};
        std::sort(best.begin(), best.end(), [](const Scored& x, const Scored& y) { return x.lcp > y.lcp; });
        return;
      }
    best.push_back({M, lcp});
    std::sort(best.begin(), best.end(), [](const Scored& x, const Scored& y) { return x.lcp > y.lcp; });
    if (best.size() > static_cast<std::size_t>(o.max_candidates)) best.pop_back();
  };
  const int ns = static_cast<int>(score_pool.size());
  auto lcp_of = [&](const Eigen::Matrix4f& M, float floor) {
    // Target points mapped into the source; matched when a source sample is within delta.
    // Staged: the first 10% of the (shuffled) points must already reach 70% of the floor.
    const Eigen::Matrix4f inv = M.inverse();
    const float s = std::cbrt(M.topLeftCorner<3, 3>().determinant());
    const float r2 = (lcp_delta / s) * (lcp_delta / s);
    const int stage = std::max(10, ns / 10);
    int hit = 0;
    for (int k = 0; k < ns; ++k) {
      const Vec3 q = transform_point(inv, T.row(score_pool[static_cast<std::size_t>(k)]).transpose());
      const KnnHit h = sindex.nearest(q.data());
      if (h.index >= 0 && h.dist2 <= r2) ++hit;
      if (k + 1 == stage && hit < 0.7f * floor * static_cast<float>(stage)) return -1.0f;
      if (hit + (ns - k - 1) < floor * ns) return -1.0f;  // cannot beat the floor
    }
    return static_cast<float>(hit) / static_cast<float>(ns);
  };

  const int m = static_cast<int>(SP.rows());
  std::vector<float> keys1, keys2;
  std::vector<std::pair<int, int>> pairs1, pairs2;
  int stale = 0;  // bases in a row without improvement
  for (int it = 0; it < o.iterations; ++it) {
    if (o.max_seconds_ms > 0 &&
        std::chrono::duration<double, std::milli>(Clock::now() - t0).count() > o.max_seconds_ms && it > 0)
      break;
    if (it >= o.min_bases && !best.empty() && best.front().lcp >= o.accept_lcp) break;
    if (o.patience > 0 && stale >= o.patience) break;
    const float best_before = best.empty() ? 0.0f : best.front().lcp;
    Base base;
    if (!draw_base(T, TN, tpool, width, 0.5f * o.delta + 0.01f * tdiam, rng, base)) {
      ++stale;
      continue;
    }
    ++res.bases;
    const float rho = base.d2 / base.d1;
    // Scale maps source -> target, so a source pair of length l matches d1 when d1 / l is in range.
    const float lo1 = o.allow_scale ? base.d1 / o.max_scale : base.d1 - 2 * eps;
    const float hi1 = o.allow_scale ? base.d1 / o.min_scale : base.d1 + 2 * eps;
    const float lo2 = o.allow_scale ? base.d2 / o.max_scale : base.d2 - 2 * eps;
    const float hi2 = o.allow_scale ? base.d2 / o.min_scale : base.d2 + 2 * eps;
    keys1.clear(), keys2.clear(), pairs1.clear(), pairs2.clear();
    const float ntol = 1.0f - cos_tol + 0.1f;
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j) {
        if (i == j) continue;
        const Vec3 pi = SP.row(i), pj = SP.row(j);
        const float l = (pj - pi).norm();
        const float nc = std::abs(SPN.row(i).dot(SPN.row(j)));
        if (l >= lo1 && l <= hi1 && std::abs(nc - base.na1) < ntol) {
          const Vec3 e = pi + base.r1 * (pj - pi);
          keys1.insert(keys1.end(), {e.x(), e.y(), e.z(), log_w * std::log(l * rho)});
          pairs1.emplace_back(i, j);
        }
        if (l >= lo2 && l <= hi2 && std::abs(nc - base.na2) < ntol) {
          const Vec3 e = pi + base.r2 * (pj - pi);
          keys2.insert(keys2.end(), {e.x(), e.y(), e.z(), log_w * std::log(l)});
          pairs2.emplace_back(i, j);
        }
      }
    if (pairs1.empty() || pairs2.empty()) {
      ++stale;
      continue;
    }
    const KnnIndex kidx(keys1.data(), static_cast<int>(pairs1.size()), 4);
    MatX3f tb(4, 3), sb(4, 3);
    for (int k = 0; k < 4; ++k) tb.row(k) = T.row(base.idx[k]);
    for (std::size_t q = 0; q < pairs2.size(); ++q) {
      const auto hits = kidx.radius(&keys2[4 * q], eps, false);
      const auto [c, d] = pairs2[q];
      const Vec3 pc = SP.row(c), pd = SP.row(d);
      const Vec3 dir2 = (pd - pc).normalized();
      for (const KnnHit& h : hits) {
        const auto [a, b] = pairs1[static_cast<std::size_t>(h.index)];
        if (a == c || a == d || b == c || b == d) continue;
        const Vec3 pa = SP.row(a), pb = SP.row(b);
        if (std::abs((pb - pa).normalized().dot(dir2) - base.cos_angle) > 0.1f) continue;
        sb.row(0) = pa, sb.row(1) = pb, sb.row(2) = pc, sb.row(3) = pd;
        const Eigen::Matrix4f M = fit_similarity(sb, tb, o.allow_scale);
        const float s = std::cbrt(M.topLeftCorner<3, 3>().determinant());
        if (o.allow_scale && (s < o.min_scale || s > o.max_scale)) continue;
        // Residual of the four points and normal agreement.
        bool ok = true;
        const Eigen::Matrix3f R = M.topLeftCorner<3, 3>() / s;
        const int sidx[4] = {a, b, c, d};
        for (int k = 0; k < 4 && ok; ++k) {
          if ((transform_point(M, sb.row(k).transpose()) - tb.row(k).transpose()).norm() > 3.0f * eps * s) ok = false;
          if (std::abs((R * SPN.row(sidx[k]).transpose()).dot(TN.row(base.idx[k]).transpose())) < cos_tol) ok = false;
        }
        if (!ok) continue;
        ++res.congruent_sets;
        // Candidates must reach half the best so far (and 30%) to be kept.
        const float floor = std::max(0.3f, best.empty() ? 0.0f : 0.5f * best.front().lcp);
        const float lcp = lcp_of(M, floor);
        if (lcp > 0) consider(M, lcp);
      }
    }
    stale = (!best.empty() && best.front().lcp > best_before + 0.01f) ? 0 : stale + 1;
  }
  for (const auto& b : best) res.candidates.push_back({b.T, b.lcp});
  return res;
}

}  // namespace inspire
