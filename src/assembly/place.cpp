#include "assembly/place.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>

#include "assembly/similarity.h"
#include "core/error.h"
#include "geometry/knn.h"
#include "geometry/normalize.h"
#include "io/export_mesh.h"
#include "sampling/sample_surface.h"

namespace inspire {

namespace {

using Clock = std::chrono::steady_clock;

void check_mesh(const Mesh& m, const char* what) {
  if (m.num_faces() == 0 || m.num_vertices() == 0) throw InputError(std::string(what) + ": the mesh has no faces");
  if (!m.V.allFinite()) throw InputError(std::string(what) + ": the mesh has NaN or infinite coordinates");
  if (m.F.size() > 0 && (m.F.minCoeff() < 0 || m.F.maxCoeff() >= m.num_vertices()))
    throw InputError(std::string(what) + ": a face indexes a vertex that does not exist");
}

// Orthonormal frame of a symmetry plane: rows e1, e2, n; origin on the plane below `centre`.
struct PlaneFrame {
  Eigen::Matrix3f R;  // rows: in-plane axes, then the normal
  Vec3 origin;
  Vec3 to_local(const Vec3& p) const { return R * (p - origin); }
};

PlaneFrame plane_frame(const SymmetryPlane& pl, const Vec3& centre, float sigma) {
  const Vec3 n = pl.normal.normalized();
  Vec3 e1 = n.unitOrthogonal();
  Vec3 e2 = n.cross(e1);
  PlaneFrame f;
  f.R.row(0) = e1.transpose();
  f.R.row(1) = sigma * e2.transpose();
  f.R.row(2) = sigma * n.transpose();
  f.origin = centre - (n.dot(centre) - pl.offset) * n;
  return f;
}

Eigen::Matrix4f frame_matrix(const PlaneFrame& f) {  // world -> local
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  m.topLeftCorner<3, 3>() = f.R;
  m.topRightCorner<3, 1>() = -f.R * f.origin;
  return m;
}

struct Hypothesis {
  Eigen::Matrix4f M;  // source unit cube -> query unit cube
  float score;
  std::string method;
};

float scale_of(const Eigen::Matrix4f& M) { return std::cbrt(M.topLeftCorner<3, 3>().determinant()); }

bool same_pose(const Eigen::Matrix4f& a, const Eigen::Matrix4f& b, const MatX3f& probe_pts) {
  // Same pose when the (source) probe points land within 3% of the unit cube of each other.
  float worst = 0;
  for (Eigen::Index i = 0; i < probe_pts.rows(); ++i)
    worst = std::max(worst, (transform_point(a, probe_pts.row(i).transpose()) - transform_point(b, probe_pts.row(i).transpose())).norm());
  return worst < 0.03f;
}

// Share of target points (a subset) with a source point within delta after mapping by M.
float lcp_score(const Eigen::Matrix4f& M, const MatX3f& T, const std::vector<int>& pool, const KnnIndex& sindex,
                float delta, float floor) {
  const Eigen::Matrix4f inv = M.inverse();
  const float s = scale_of(M);
  const float r2 = (delta / s) * (delta / s);
  const int n = static_cast<int>(pool.size());
  const int stage = std::max(10, n / 10);
  int hit = 0;
  for (int k = 0; k < n; ++k) {
    const Vec3 q = transform_point(inv, T.row(pool[static_cast<std::size_t>(k)]).transpose());
    const KnnHit h = sindex.nearest(q.data());
    if (h.index >= 0 && h.dist2 <= r2) ++hit;
    if (k + 1 == stage && hit < 0.7f * floor * static_cast<float>(stage)) return -1.0f;  // hopeless early
    if (hit + (n - k - 1) < floor * n) return -1.0f;
  }
  return static_cast<float>(hit) / static_cast<float>(n);
}

// The paper's faster variant: align the symmetry planes (both normal signs), then two widely
// separated query points and every source pair fix rotation about the normal, in-plane
// translation and scale.
std::vector<Hypothesis> symmetry_hypotheses(const SampleSet& qs, const SymmetryPlane& qp, const SampleSet& ss,
                                            const SymmetryPlane& sp, const KnnIndex& sindex,
                                            const PlacementOptions& o, std::mt19937_64& rng) {
  std::vector<Hypothesis> out;
  const Vec3 qc = qs.P.colwise().mean().transpose(), sc = ss.P.colwise().mean().transpose();
  const PlaneFrame fq = plane_frame(qp, qc, 1.0f);
  // Source subset.
  std::vector<int> sidx(static_cast<std::size_t>(ss.size()));
  std::iota(sidx.begin(), sidx.end(), 0);
  std::shuffle(sidx.begin(), sidx.end(), rng);
  sidx.resize(std::min<std::size_t>(sidx.size(), static_cast<std::size_t>(o.four_pcs.source_points)));
  std::vector<int> qidx(static_cast<std::size_t>(qs.size()));
  std::iota(qidx.begin(), qidx.end(), 0);
  std::shuffle(qidx.begin(), qidx.end(), rng);
  std::vector<int> score_pool(qidx.begin(), qidx.begin() + std::min<std::ptrdiff_t>(qs.size(), o.four_pcs.score_points));
  qidx.resize(std::min<std::size_t>(qidx.size(), 200));
  // Source sample spacing sets the tolerance.
  MatX3f SP(static_cast<Eigen::Index>(sidx.size()), 3);
  for (std::size_t i = 0; i < sidx.size(); ++i) SP.row(static_cast<Eigen::Index>(i)) = ss.P.row(sidx[i]);
  const KnnIndex spi(SP);
  std::vector<float> nn;
  for (Eigen::Index i = 0; i < SP.rows(); ++i) {
    auto h = spi.knn(SP.row(i).data(), 2);
    if (h.size() == 2) nn.push_back(std::sqrt(h[1].dist2));
  }
  std::sort(nn.begin(), nn.end());
  const float eps = std::max(nn.empty() ? 0.05f : nn[nn.size() / 2], 0.5f * o.four_pcs.delta);
  const float cos_tol = std::cos(o.four_pcs.normal_tolerance_deg * 3.14159265f / 180.0f);

  // Query point pairs: widely separated in the plane.
  std::vector<Vec3> ql(qidx.size());
  for (std::size_t i = 0; i < qidx.size(); ++i) ql[i] = fq.to_local(qs.P.row(qidx[i]).transpose());
  // Several random pairs that are at least half as far apart (in the plane) as the widest: the
  // very widest may lie on a part the source lacks.
  float widest = 0;
  for (std::size_t i = 0; i < qidx.size(); ++i)
    for (std::size_t j = i + 1; j < qidx.size(); ++j) widest = std::max(widest, (ql[i].head<2>() - ql[j].head<2>()).norm());
  std::vector<std::pair<int, int>> qpairs;
  std::uniform_int_distribution<int> pick(0, static_cast<int>(qidx.size()) - 1);
  for (int attempt = 0; attempt < 2000 && static_cast<int>(qpairs.size()) < o.symmetry_pairs; ++attempt) {
    const int i = pick(rng), j = pick(rng);
    if (i != j && (ql[static_cast<std::size_t>(i)].head<2>() - ql[static_cast<std::size_t>(j)].head<2>()).norm() >= 0.5f * widest)
      qpairs.emplace_back(i, j);
  }

  std::vector<Hypothesis> best;
  for (float sigma : {1.0f, -1.0f}) {
    const PlaneFrame fs = plane_frame(sp, sc, sigma);
    const Eigen::Matrix4f Fs = frame_matrix(fs), Fq_inv = frame_matrix(fq).inverse();
    std::vector<Vec3> sl(sidx.size()), sn(sidx.size());
    for (std::size_t i = 0; i < sidx.size(); ++i) {
      sl[i] = fs.to_local(ss.P.row(sidx[i]).transpose());
      sn[i] = fs.R * ss.N.row(sidx[i]).transpose();
    }
    for (auto [qa, qb] : qpairs) {
      const Vec3 q1 = ql[static_cast<std::size_t>(qa)], q2 = ql[static_cast<std::size_t>(qb)];
      const Vec3 n1 = fq.R * qs.N.row(qidx[static_cast<std::size_t>(qa)]).transpose();
      const Vec3 n2 = fq.R * qs.N.row(qidx[static_cast<std::size_t>(qb)]).transpose();
      const Eigen::Vector2f dq = (q2 - q1).head<2>();
      const float lq = dq.norm();
      for (std::size_t i = 0; i < sl.size(); ++i)
        for (std::size_t j = 0; j < sl.size(); ++j) {
          if (i == j) continue;
          const Eigen::Vector2f dp = (sl[j] - sl[i]).head<2>();
          const float lp = dp.norm();
          if (lp < 1e-6f) continue;
          const float s = lq / lp;
          if (s < o.four_pcs.min_scale || s > o.four_pcs.max_scale) continue;
          if (std::abs(q1.z() - s * sl[i].z()) > eps || std::abs(q2.z() - s * sl[j].z()) > eps) continue;
          const float phi = std::atan2(dq.y(), dq.x()) - std::atan2(dp.y(), dp.x());
          Eigen::Matrix3f Rz = Eigen::AngleAxisf(phi, Vec3::UnitZ()).toRotationMatrix();
          if (std::abs((Rz * sn[i]).dot(n1)) < cos_tol || std::abs((Rz * sn[j]).dot(n2)) < cos_tol) continue;
          Vec3 t = Vec3::Zero();
          t.head<2>() = q1.head<2>() - s * (Rz * sl[i]).head<2>();
          const Eigen::Matrix4f L = similarity_matrix(Rz, s, t);
          const Eigen::Matrix4f M = Fq_inv * L * Fs;
          const float floor = std::max({0.3f, best.size() < 8 ? 0.0f : best.back().score,
                                        best.empty() ? 0.0f : 0.6f * best.front().score});
          const float sc2 = lcp_score(M, qs.P, score_pool, sindex, std::max(o.four_pcs.delta, eps), floor);
          if (sc2 <= 0) continue;
          best.push_back({M, sc2, "symmetry"});
          std::sort(best.begin(), best.end(), [](const Hypothesis& a, const Hypothesis& b) { return a.score > b.score; });
          if (best.size() > 16) best.pop_back();
        }
    }
  }
  return best;
}

}  // namespace

Mesh transformed_part(const Mesh& source_model, const std::vector<int>& part_faces, const Eigen::Matrix4f& transform) {
  for (int f : part_faces)
    if (f < 0 || f >= source_model.num_faces())
      throw InputError("part: face " + std::to_string(f) + " is outside the source model");
  if (source_model.F.size() > 0 && (source_model.F.minCoeff() < 0 || source_model.F.maxCoeff() >= source_model.num_vertices()))
    throw InputError("source model: a face indexes a vertex that does not exist");
  Mesh part = extract_faces(source_model, part_faces);
  transform_mesh(part, transform);
  return part;
}

PlacementResult place_suggestion(const Mesh& query, const Mesh& source_model, const std::vector<int>& part_faces,
                                 const PlacementOptions& o) {
  const auto t0 = Clock::now();
  check_mesh(query, "query");
  check_mesh(source_model, "source model");
  for (int f : part_faces)
    if (f < 0 || f >= source_model.num_faces())
      throw InputError("part: face " + std::to_string(f) + " is outside the source model (" +
                       std::to_string(source_model.num_faces()) + " faces)");
  // What to align: the source model without the part (the query lacks it), unless that leaves
  // too little.
  Mesh src;
  if (o.exclude_part && !part_faces.empty()) {
    std::vector<char> in_part(static_cast<std::size_t>(source_model.num_faces()), 0);
    for (int f : part_faces) in_part[static_cast<std::size_t>(f)] = 1;
    std::vector<int> rest;
    for (int f = 0; f < source_model.num_faces(); ++f)
      if (!in_part[static_cast<std::size_t>(f)]) rest.push_back(f);
    if (rest.size() * 10 >= static_cast<std::size_t>(source_model.num_faces())) src = extract_faces(source_model, rest);
  }
  if (src.num_faces() == 0) src = source_model;

  Mesh qn = query, sn = src;
  const Similarity tq = normalize_to_unit_cube(qn);
  const Similarity ts = normalize_to_unit_cube(sn);
  SampleSurfaceOptions so;
  so.count = o.samples;
  so.seed = o.seed;
  const SampleSet qs = sample_surface(qn, so);
  so.seed = o.seed + 1;
  const SampleSet ss = sample_surface(sn, so);
  PlacementResult res;
  res.method = "none";
  auto finish = [&](PlacementResult& r) {
    r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return r;
  };
  if (qs.size() < 8 || ss.size() < 8) {
    res.message = "a shape has no surface area to align";
    res.transform = similarity_matrix(Similarity{1.0f / tq.scale, -tq.translation / tq.scale}) * similarity_matrix(ts);
    if (!part_faces.empty()) res.part = transformed_part(source_model, part_faces, res.transform);
    return finish(res);
  }
  const KnnIndex sindex(ss.P);
  std::mt19937_64 rng(o.seed * 0x9E3779B97F4A7C15ull + 7);

  std::vector<Hypothesis> hyps;
  if (o.use_symmetry) {
    const SymmetryPlane qp = detect_symmetry(qs, o.symmetry);
    const SymmetryPlane sp = qp.found ? detect_symmetry(ss, o.symmetry) : SymmetryPlane{};
    if (qp.found && sp.found) hyps = symmetry_hypotheses(qs, qp, ss, sp, sindex, o, rng);
  }
  // ICP subsets.
  std::vector<int> sub(static_cast<std::size_t>(qs.size()));
  std::iota(sub.begin(), sub.end(), 0);
  std::shuffle(sub.begin(), sub.end(), rng);
  sub.resize(std::min<std::size_t>(sub.size(), static_cast<std::size_t>(o.icp_points)));
  MatX3f qsub(static_cast<Eigen::Index>(sub.size()), 3), qsubn(static_cast<Eigen::Index>(sub.size()), 3);
  for (std::size_t i = 0; i < sub.size(); ++i) {
    qsub.row(static_cast<Eigen::Index>(i)) = qs.P.row(sub[i]);
    qsubn.row(static_cast<Eigen::Index>(i)) = qs.N.row(sub[i]);
  }
  const MatX3f* qsub_normals = o.point_to_plane ? &qsubn : nullptr;
  const MatX3f* q_normals = o.point_to_plane ? &qs.N : nullptr;

  // Probe points (source) for telling poses apart.
  MatX3f probe(8, 3);
  for (int i = 0; i < 8; ++i) probe.row(i) = ss.P.row((i * ss.size()) / 8);

  std::vector<Hypothesis> refined;
  auto refine = [&](const std::vector<Hypothesis>& hs) {
    int done = 0;
    for (const Hypothesis& h : hs) {
      if (done >= o.refine_candidates) break;
      bool dup = false;
      for (const auto& r : refined)
        if (same_pose(r.M, h.M, probe)) dup = true;
      if (dup) continue;
      ++done;
      IcpResult ir = icp(ss.P, sindex, qsub, h.M, o.icp, qsub_normals);
      bool dup2 = false;
      for (auto& r : refined)
        if (same_pose(r.M, ir.transform, probe)) {
          dup2 = true;
          if (ir.inlier_fraction > r.score) r = {ir.transform, ir.inlier_fraction, h.method};
        }
      if (!dup2) refined.push_back({ir.transform, ir.inlier_fraction, h.method});
    }
    std::sort(refined.begin(), refined.end(), [](const Hypothesis& a, const Hypothesis& b) { return a.score > b.score; });
  };
  refine(hyps);
  if (refined.empty() || refined.front().score < o.accept_confidence) {
    FourPcsOptions fo = o.four_pcs;
    fo.seed = o.seed;
    const FourPcsResult fr = four_pcs(ss.P, ss.N, qs.P, qs.N, fo);
    std::vector<Hypothesis> h4;
    for (const auto& c : fr.candidates) h4.push_back({c.transform, c.lcp, "4pcs"});
    refine(h4);
  }
  if (refined.empty()) {
    res.message = "no alignment found (no congruent point sets between the query and the source model)";
    res.transform = similarity_matrix(Similarity{1.0f / tq.scale, -tq.translation / tq.scale}) * similarity_matrix(ts);
    res.confidence = 0;
    res.confident = false;
    if (!part_faces.empty()) res.part = transformed_part(source_model, part_faces, res.transform);
    return finish(res);
  }
  // Polish the best few on every query sample; confidence on all samples.
  const Eigen::Matrix4f to_orig_q = similarity_matrix(Similarity{1.0f / tq.scale, -tq.translation / tq.scale});
  const Eigen::Matrix4f from_orig_s = similarity_matrix(ts);
  const Vec3 qlo = query.V.colwise().minCoeff(), qhi = query.V.colwise().maxCoeff();
  const float qdiag_unit = ((qhi - qlo) * tq.scale).norm();
  IcpOptions polish = o.icp;
  polish.max_iterations = 10;
  // Coverage both ways: the query may hold more than the source (parts already added), so the
  // share of the source lying on the query counts too (once a quarter of the query is covered,
  // so a small flat source cannot claim any flat spot).
  const KnnIndex qindex(qs.P);
  auto source_coverage = [&](const Eigen::Matrix4f& M) {
    const float r2 = o.icp.inlier_distance * o.icp.inlier_distance;
    int in = 0;
    for (Eigen::Index i = 0; i < ss.P.rows(); ++i) {
      const Vec3 p = transform_point(M, ss.P.row(i).transpose());
      const KnnHit h = qindex.nearest(p.data());
      in += h.index >= 0 && h.dist2 <= r2;
    }
    return static_cast<float>(in) / static_cast<float>(std::max<Eigen::Index>(1, ss.P.rows()));
  };
  for (std::size_t k = 0; k < refined.size(); ++k) {
    if (static_cast<int>(k) >= o.polish_candidates) break;
    const IcpResult ir = icp(ss.P, sindex, qs.P, refined[k].M, polish, q_normals);
    refined[k].M = ir.transform;
    refined[k].score = ir.inlier_fraction;
    PlacementCandidate c;
    c.transform = to_orig_q * ir.transform * from_orig_s;
    c.confidence = ir.inlier_fraction >= 0.25f ? std::max(ir.inlier_fraction, source_coverage(ir.transform))
                                               : ir.inlier_fraction;
    c.rms = qdiag_unit > 0 ? ir.rms / qdiag_unit : 0;
    c.method = refined[k].method;
    res.candidates.push_back(c);
  }
  std::stable_sort(res.candidates.begin(), res.candidates.end(),
                   [](const PlacementCandidate& a, const PlacementCandidate& b) { return a.confidence > b.confidence; });
  const PlacementCandidate& b = res.candidates.front();
  res.transform = b.transform;
  res.confidence = b.confidence;
  res.method = b.method;
  res.confident = b.confidence >= o.min_confidence;
  res.ambiguous = res.candidates.size() > 1 && res.candidates[1].confidence >= b.confidence - o.ambiguity;
  if (!res.confident)
    res.message = "low confidence: only " + std::to_string(static_cast<int>(std::lround(100 * b.confidence))) +
                  "% of the query and the aligned source model lie on each other; place the part by hand";
  else if (res.ambiguous)
    res.message = "ambiguous: another pose scores almost as well (see candidates)";
  if (!part_faces.empty()) res.part = transformed_part(source_model, part_faces, res.transform);
  return finish(res);
}

PlacementResult align_models(const Mesh& query, const Mesh& source_model, const PlacementOptions& options) {
  return place_suggestion(query, source_model, {}, options);
}

}  // namespace inspire
