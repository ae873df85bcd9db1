#include "segmentation/segment_mesh.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <cmath>
#include <map>
#include <string>

#include "core/error.h"
#include "segmentation/shell_parts.h"

namespace inspire {

namespace {

double since(std::chrono::steady_clock::time_point& t) {
  const auto now = std::chrono::steady_clock::now();
  const double s = std::chrono::duration<double>(now - t).count();
  t = now;
  return s;
}

void validate(const Mesh& mesh, const SampleSet& s) {
  const int nv = mesh.num_vertices(), nf = mesh.num_faces(), n = s.size();
  if (!mesh.V.allFinite()) throw InputError("segment_mesh: mesh has NaN or infinite vertex coordinates");
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.F(f, k) < 0 || mesh.F(f, k) >= nv)
        throw InputError("segment_mesh: face " + std::to_string(f) + " refers to vertex " + std::to_string(mesh.F(f, k)) +
                         " of " + std::to_string(nv));
  if (static_cast<int>(s.face.size()) != n)
    throw InputError("segment_mesh: " + std::to_string(s.face.size()) + " sample faces for " + std::to_string(n) + " samples");
  if (!s.sdf.empty() && static_cast<int>(s.sdf.size()) != n)
    throw InputError("segment_mesh: " + std::to_string(s.sdf.size()) + " SDF values for " + std::to_string(n) + " samples");
  if (s.N.rows() != 0 && s.N.rows() != n)
    throw InputError("segment_mesh: " + std::to_string(s.N.rows()) + " sample normals for " + std::to_string(n) + " samples");
  if (!s.P.allFinite()) throw InputError("segment_mesh: samples have NaN or infinite positions");
  for (int i = 0; i < n; ++i)
    if (s.face[static_cast<size_t>(i)] < 0 || s.face[static_cast<size_t>(i)] >= nf)
      throw InputError("segment_mesh: sample " + std::to_string(i) + " lies on face " + std::to_string(s.face[static_cast<size_t>(i)]) +
                       " of " + std::to_string(nf));
}

}  // namespace

SegmentationResult segment_mesh(const Mesh& mesh_in, const SampleSet& samples_in, const SegmentationOptions& options) {
  auto t0 = std::chrono::steady_clock::now(), t = t0;
  validate(mesh_in, samples_in);
  SegmentationResult res;
  const int nf = mesh_in.num_faces();
  const int n = samples_in.size();
  if (nf == 0) return res;

  // Work in the unit cube of the mesh's bounding box (double precision for the mapping, so huge
  // or tiny coordinates are fine).
  const Eigen::Vector3d lo = mesh_in.V.colwise().minCoeff().transpose().cast<double>();
  const Eigen::Vector3d hi = mesh_in.V.colwise().maxCoeff().transpose().cast<double>();
  const double extent = (hi - lo).maxCoeff();
  const double scale = extent > 0 && std::isfinite(extent) ? 1.0 / extent : 1.0;
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  auto to_unit = [&](const auto& row) {
    return Vec3(((row.transpose().template cast<double>() - centre) * scale + Eigen::Vector3d::Constant(0.5)).template cast<float>());
  };
  Mesh mesh;
  mesh.F = mesh_in.F;
  mesh.face_node = mesh_in.face_node;
  mesh.V.resize(mesh_in.V.rows(), 3);
  for (Eigen::Index i = 0; i < mesh_in.V.rows(); ++i) mesh.V.row(i) = to_unit(mesh_in.V.row(i));
  SampleSet s;
  s.P.resize(n, 3);
  for (int i = 0; i < n; ++i) s.P.row(i) = to_unit(samples_in.P.row(i));
  s.N.resize(n, 3);
  s.face = samples_in.face;
  s.sdf = samples_in.sdf;
  for (auto& v : s.sdf)
    if (!std::isfinite(v)) v = 0;

  const FaceGraph fg = build_face_graph(mesh, options.face_graph);
  // Outward sample normals from the consistently oriented faces (the stored ones may be flipped
  // on soups); a degenerate face keeps the sample's given normal.
  for (int i = 0; i < n; ++i) {
    const int f = s.face[static_cast<size_t>(i)];
    Vec3 nn = fg.normal.row(f) * static_cast<float>(fg.orientation[static_cast<size_t>(f)]);
    if (nn.squaredNorm() == 0 && samples_in.N.rows() == n) nn = samples_in.N.row(i);
    s.N.row(i) = nn;
  }
  if (options.normal_smoothing > 0) s.N = smooth_normals(s.P, s.N, options.normal_smoothing);
  res.timings.face_graph = since(t);
  std::vector<int> labels(static_cast<size_t>(n), 0);
  int L = n > 0 ? 1 : 0;
  FaceVoteMirror vote_mirror;
  bool use_vote_mirror = false;
  if (n > 1) {
    const SampleGraph graph = build_sample_graph(s, options.graph);
    res.graph_edges = static_cast<int>(graph.edges.size());
    res.timings.sample_graph = since(t);
    std::vector<int> partners;
    if (options.use_symmetry) {
      res.symmetry = detect_symmetry(s, options.symmetry);
      if (res.symmetry.found) partners = mirror_partners(s, res.symmetry, 2.0f * std::max(graph.mean_spatial_edge, 1e-6f));
    }
    res.timings.symmetry = since(t);
    SdfGraphCutOptions cut_opt = options.cut;
    if (!partners.empty()) cut_opt.mirror = &partners;
    const SdfGraphCutResult cut = sdf_graph_cut(s, graph, cut_opt);
    res.clusters_after_cut = cut.num_clusters;
    res.timings.graph_cut = since(t);
    const SampleGraph local = build_sample_graph(s, options.local_graph);
    std::vector<int> clusters = cut.cluster;
    if (options.crease_split_bend <= 2.0f)
      clusters = split_at_creases(local, clusters, options.crease_split_bend, options.merge.min_cluster_samples);
    std::unique_ptr<RayScene> scene;
    if (options.merge.visibility_weight > 0) scene = std::make_unique<RayScene>(mesh);
    if (options.branch_persistence > 0)
      clusters = split_branches(local, clusters, options.branch_persistence, options.merge.min_cluster_samples);
    const ConvexityMergeResult merged = convexity_merge(s, local, clusters, options.merge, scene.get());
    labels = merged.cluster;
    res.clusters_after_merge = merged.num_clusters;
    const int min_samples = std::max(2, static_cast<int>(std::ceil(options.min_segment_fraction * n)));
    L = absorb_small_clusters(local, labels, min_samples);
    if (res.symmetry.found) {
      labels = symmetrize_labels(s, local, labels, res.symmetry, partners, 1.5f * local.mean_spatial_edge);
      L = absorb_small_clusters(local, labels, min_samples);
      // Mirror image of each segment: the segment most of its samples' partners are in. Faces
      // then vote symmetrically too (mirrored shape -> mirrored face segments: on a synthetic
      // body with mirrored limbs, mirror faces agree 0.94 -> 0.99).
      std::vector<std::map<int, int>> votes(static_cast<size_t>(L));
      for (int i = 0; i < n; ++i) {
        const int p = partners[static_cast<size_t>(i)];
        if (p >= 0) ++votes[static_cast<size_t>(labels[static_cast<size_t>(i)])][labels[static_cast<size_t>(p)]];
      }
      vote_mirror.label_map.resize(static_cast<size_t>(L));
      for (int l = 0; l < L; ++l) {
        int best = l, best_n = 0;
        for (const auto& [m, c] : votes[static_cast<size_t>(l)])
          if (c > best_n) {
            best = m;
            best_n = c;
          }
        vote_mirror.label_map[static_cast<size_t>(l)] = best;
      }
      vote_mirror.normal = res.symmetry.normal;
      vote_mirror.offset = res.symmetry.offset;
      vote_mirror.max_dist = 2.0f * std::max(local.mean_spatial_edge, 1e-6f);
      use_vote_mirror = options.symmetric_face_vote;
    }
  }
  res.timings.merge = since(t);
  const FaceTransferResult tr = transfer_labels_to_faces(mesh, fg, s, labels, std::max(1, L), options.transfer,
                                                          use_vote_mirror ? &vote_mirror : nullptr);
  res.face_segment = tr.face_label;
  res.num_segments = compact_labels(res.face_segment);
  // The artist's shells are parts; the SDF segments stay inside a large organic shell only.
  ShellPartsOptions shell_options = options.shells;
  shell_options.enabled = shell_options.enabled && n > 1;  // no samples: one segment, as documented
  const ShellPartsResult shells = shell_parts(mesh, fg, res.face_segment, shell_options);
  res.shells = shells.shells;
  res.shell_parts = shells.applied;
  if (shells.applied) {
    res.face_segment = shells.face_segment;
    res.num_segments = compact_labels(res.face_segment);
  }
  res.timings.transfer = since(t);

  // Outputs in the caller's units.
  if (res.symmetry.found || res.symmetry.score > 0) {
    // x_unit = (x - centre) * scale + 0.5; plane n.x_unit = d  ->  n.x = (d - 0.5 n.1) / scale + n.centre
    const Vec3 nrm = res.symmetry.normal;
    const double d = (res.symmetry.offset - 0.5 * (nrm.x() + nrm.y() + nrm.z())) / scale + nrm.cast<double>().dot(centre);
    res.symmetry.offset = static_cast<float>(d);
  }
  res.sample_segment.assign(static_cast<size_t>(n), 0);
  for (int i = 0; i < n; ++i) res.sample_segment[static_cast<size_t>(i)] = res.face_segment[static_cast<size_t>(s.face[static_cast<size_t>(i)])];
  res.segments.assign(static_cast<size_t>(res.num_segments), SegmentStats{});
  std::vector<Eigen::Vector3d> csum(static_cast<size_t>(res.num_segments), Eigen::Vector3d::Zero());
  std::vector<double> wsum(static_cast<size_t>(res.num_segments), 0.0);
  for (int f = 0; f < nf; ++f) {
    auto& st = res.segments[static_cast<size_t>(res.face_segment[static_cast<size_t>(f)])];
    ++st.faces;
    const double a = fg.area[static_cast<size_t>(f)] / (scale * scale);
    st.area += a;
    const Vec3 c = (mesh_in.V.row(mesh_in.F(f, 0)) + mesh_in.V.row(mesh_in.F(f, 1)) + mesh_in.V.row(mesh_in.F(f, 2))) / 3.0f;
    const size_t l = static_cast<size_t>(res.face_segment[static_cast<size_t>(f)]);
    const double w = a > 0 && std::isfinite(a) ? a : 1e-30;
    csum[l] += w * c.cast<double>();
    wsum[l] += w;
  }
  std::vector<double> sdf_sum(static_cast<size_t>(res.num_segments), 0.0);
  for (int i = 0; i < n; ++i) {
    auto& st = res.segments[static_cast<size_t>(res.sample_segment[static_cast<size_t>(i)])];
    ++st.samples;
    if (!s.sdf.empty()) sdf_sum[static_cast<size_t>(res.sample_segment[static_cast<size_t>(i)])] += s.sdf[static_cast<size_t>(i)];
  }
  for (int l = 0; l < res.num_segments; ++l) {
    auto& st = res.segments[static_cast<size_t>(l)];
    const double w = wsum[static_cast<size_t>(l)];
    st.centroid = w > 0 ? Vec3((csum[static_cast<size_t>(l)] / w).cast<float>()) : Vec3::Zero();
    st.mean_sdf = st.samples ? static_cast<float>(sdf_sum[static_cast<size_t>(l)] / st.samples) : 0.0f;
  }
  res.timings.total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace inspire
