#include "eval/eval_tunables.h"

#include "suggest/suggest_tuning.h"

namespace inspire {

namespace {

void add_sampling(Tunables& t, SampleSurfaceOptions& o, const std::string& p) {
  t.add(p + "count", &o.count, "surface samples per model (paper: 3000)");
  t.add(p + "seed", &o.seed, "sampling seed");
}

void add_sdf(Tunables& t, ShapeDiameterOptions& o, const std::string& p) {
  t.add(p + "cone_angle_deg", &o.cone_angle_deg, "full apex angle of the cone of rays (paper: 120)");
  t.add(p + "rays", &o.rays, "rays per cone (paper: about 30)");
  t.add(p + "parity_rays", &o.parity_rays, "rays per side voting on inside / outside");
  t.add(p + "reject_outliers", &o.reject_outliers, "keep only rays within one standard deviation of the median");
  t.add(p + "origin_offset", &o.origin_offset, "hits closer than this times the diagonal are ignored");
  t.add(p + "trusted_orientation", &o.trusted_orientation, "agreement needed to trust the orientation");
  t.add(p + "min_hit_fraction", &o.min_hit_fraction, "below this share of hits the other side is tried");
  t.add(p + "log_alpha", &o.log_alpha, "Shapira's alpha of the log normalization");
  t.add(p + "smooth_neighbors", &o.smooth_neighbors, "bilateral smoothing over this many neighbours (0: off)");
  t.add(p + "smooth_range", &o.smooth_range, "smoothing's SDF-difference sigma");
  t.add(p + "orient_normals", &o.orient_normals, "flip sample normals outward");
}

void add_d3(Tunables& t, D3Options& o, const std::string& p) {
  t.add(p + "bins", &o.bins, "bins per axis");
  t.add(p + "pair_weight_floor", &o.pair_weight_floor, "lowest weight of a sample pair");
  t.add(p + "log_alpha", &o.log_alpha, "alpha of the SDF log axis");
  t.add(p + "log_range_percentile", &o.log_range_percentile, "percentile the log axis range is taken at");
  t.add(p + "centrality_scale", &o.centrality_scale, "scale of the centrality channel");
  t.add(p + "own_bin_mass", &o.own_bin_mass, "mass a splatted value puts in its own bin");
  t.add(p + "sigma_bins", &o.sigma_bins, "splat sigma in bins (0: from own_bin_mass)");
  t.add(p + "splat_radius", &o.splat_radius, "splat radius in bins");
  t.add(p + "fixed_max_distance", &o.fixed_max_distance, "distance axis range when fixed");
  t.add(p + "sdf_subbins", &o.sdf_subbins, "sub-bins of the SDF axes");
  t.add(p + "distance_subbins", &o.distance_subbins, "sub-bins of the distance axis");
  t.add(p + "max_pairs", &o.max_pairs, "sample pairs used (0: all)");
  t.add(p + "seed", &o.seed, "pair subsampling seed");
}

void add_d2(Tunables& t, D2Options& o, const std::string& p) {
  t.add(p + "bins", &o.bins, "distance bins");
  t.add(p + "own_bin_mass", &o.own_bin_mass, "mass a splatted value puts in its own bin");
  t.add(p + "sigma_bins", &o.sigma_bins, "splat sigma in bins (0: from own_bin_mass)");
  t.add(p + "splat_radius", &o.splat_radius, "splat radius in bins");
  t.add(p + "fixed_max_distance", &o.fixed_max_distance, "distance axis range when fixed");
  t.add(p + "distance_subbins", &o.distance_subbins, "sub-bins of the distance axis");
}

void add_graph(Tunables& t, SampleGraphOptions& o, const std::string& p) {
  t.add(p + "k", &o.k, "nearest neighbours (paper: 40)");
  t.add(p + "sdf_weight", &o.sdf_weight, "weight c of the SDF coordinate");
  t.add(p + "mutual", &o.mutual, "join mutual neighbours only");
  t.add(p + "min_degree", &o.min_degree, "lowest degree kept");
}

void add_segmentation(Tunables& t, SegmentationOptions& o, const std::string& p) {
  add_graph(t, o.graph, p + "graph.");
  add_graph(t, o.local_graph, p + "local_graph.");
  SdfGraphCutOptions& c = o.cut;
  t.add(p + "cut.levels", &c.levels, "GMM levels of the first partition");
  t.add(p + "cut.log_alpha", &c.log_alpha, "alpha of the SDF log normalization");
  t.add(p + "cut.smoothness", &c.smoothness, "smoothness of the graph cut");
  t.add(p + "cut.sdf_sigma", &c.sdf_sigma, "SDF sigma of the edge weights");
  t.add(p + "cut.crease_weight", &c.crease_weight, "weight of creases in the edge weights");
  t.add(p + "cut.em_iterations", &c.em_iterations, "EM iterations of the GMM");
  t.add(p + "cut.max_cycles", &c.max_cycles, "alpha-expansion cycles");
  t.add(p + "crease_split_bend", &o.crease_split_bend, "bend that splits along a crease");
  t.add(p + "branch_persistence", &o.branch_persistence, "persistence of a branch split");
  t.add(p + "normal_smoothing", &o.normal_smoothing, "normals averaged over this many neighbours (0: off)");
  ConvexityMergeOptions& m = o.merge;
  t.add(p + "merge.threshold", &m.threshold, "merge when the union's cost is below this");
  t.add(p + "merge.visibility_weight", &m.visibility_weight, "weight of the visibility measure");
  t.add(p + "merge.global_visibility_weight", &m.global_visibility_weight, "weight of the global visibility measure");
  t.add(p + "merge.junction_weight", &m.junction_weight, "weight of the junction measure");
  t.add(p + "merge.global_weight", &m.global_weight, "weight of the global convexity measure");
  t.add(p + "merge.sdf_weight", &m.sdf_weight, "weight of the SDF difference");
  t.add(p + "merge.chords", &m.chords, "chords per pair for visibility");
  t.add(p + "merge.junction_radius", &m.junction_radius, "radius of a junction");
  t.add(p + "merge.facing", &m.facing, "chords only between facing samples");
  t.add(p + "merge.use_max", &m.use_max, "the maximum of the measures instead of their sum");
  t.add(p + "merge.min_cluster_samples", &m.min_cluster_samples, "smaller clusters merge first");
  t.add(p + "merge.min_shared_edges", &m.min_shared_edges, "clusters sharing fewer edges are not adjacent");
  t.add(p + "merge.max_hull_points", &m.max_hull_points, "points per convex hull");
  t.add(p + "merge.min_clusters", &m.min_clusters, "stop merging at this many clusters");
  t.add(p + "use_symmetry", &o.use_symmetry, "detect and respect a global reflective plane");
  t.add(p + "symmetry.match_dist", &o.symmetry.match_dist, "mirror match distance");
  t.add(p + "symmetry.sdf_tolerance", &o.symmetry.sdf_tolerance, "SDF tolerance of a mirror match");
  t.add(p + "symmetry.min_score", &o.symmetry.min_score, "lowest score of an accepted plane");
  t.add(p + "transfer.neighbours", &o.transfer.neighbours, "samples voting for a face");
  t.add(p + "transfer.own_sample_weight", &o.transfer.own_sample_weight, "weight of a face's own samples");
  t.add(p + "transfer.regularize", &o.transfer.regularize, "regularize the boundaries");
  t.add(p + "transfer.smoothness", &o.transfer.smoothness, "boundary smoothness");
  t.add(p + "transfer.crease_sigma", &o.transfer.crease_sigma, "crease sigma of the boundary cost");
  t.add(p + "transfer.vote_floor", &o.transfer.vote_floor, "lowest vote share");
  t.add(p + "transfer.min_region_area", &o.transfer.min_region_area, "regions smaller than this merge");
  t.add(p + "symmetric_face_vote", &o.symmetric_face_vote, "faces also vote through their mirror image");
  t.add(p + "min_segment_fraction", &o.min_segment_fraction, "segments smaller than this share merge");
  ShellPartsOptions& sh = o.shells;
  t.add(p + "shells.enabled", &sh.enabled, "segment along the model's separate shells");
  t.add(p + "shells.min_shell_share", &sh.min_shell_share, "smaller shells join the nearest larger one");
  t.add(p + "shells.min_coverage", &sh.min_coverage, "share of the area the larger shells must cover");
  t.add(p + "shells.max_parts", &sh.max_parts, "more larger shells than this: SDF segments only");
  t.add(p + "shells.organic_share", &sh.organic_share, "a shell this large keeps its SDF segments");
  t.add(p + "shells.min_sdf_share", &sh.min_sdf_share, "smaller SDF segments of such a shell join its largest");
  t.add(p + "shells.node_slack", &sh.node_slack, "a shell of its own node may be this much farther");
}

void add_local(Tunables& t, LocalSignatureOptions& o, const std::string& p) {
  t.add(p + "spin_bins", &o.spin_bins, "spin image bins per axis (paper: 32)");
  t.add(p + "spin_extent", &o.spin_extent, "spin image extent");
  t.add(p + "sdf_bins", &o.sdf_bins, "SDF bins of the SDF-distance histogram");
  t.add(p + "dist_bins", &o.dist_bins, "distance bins of the SDF-distance histogram");
  t.add(p + "radius", &o.radius, "neighbourhood radius of the SDF-distance histogram");
  t.add(p + "sdf_max", &o.sdf_max, "SDF axis range");
  t.add(p + "attenuation", &o.attenuation, "pyramid level weight");
}

void add_panorama(Tunables& t, PanoramaOptions& o, const std::string& p) {
  t.add(p + "angles", &o.angles, "cells around each cylinder");
  t.add(p + "heights", &o.heights, "cells along each cylinder's axis");
  t.add(p + "supersampling", &o.supersampling, "rays per cell along each direction");
  t.add(p + "angular_coefficients", &o.angular_coefficients, "DFT frequencies kept around the axis");
  t.add(p + "axial_coefficients", &o.axial_coefficients, "DFT frequencies kept along the axis");
  t.add(p + "extent", &o.extent, "cylinder radius and half height, in mean sample distances");
  t.add(p + "power", &o.power, "features are magnitude^power");
}

}  // namespace

void add_tunables(Tunables& t, RerankOptions& o, const std::string& p) {
  t.add(p + "neighbours", &o.neighbours, "neighbours k of each row");
  t.add(p + "weight_scale", &o.weight_scale, "edge weight exp(-scale (d / median d)^2)");
  t.add(p + "raw_weight", &o.raw_weight, "share of the raw similarity in the score");
}

void add_tunables(Tunables& t, AnalyzeOptions& o, const std::string& p) {
  add_sampling(t, o.sampling, p + "sampling.");
  add_sdf(t, o.sdf, p + "sdf.");
  add_d3(t, o.d3, p + "d3.");
  add_d2(t, o.d2, p + "d2.");
  add_segmentation(t, o.segmentation, p + "segmentation.");
  add_local(t, o.local, p + "local.");
  add_panorama(t, o.panorama, p + "panorama.");
}

void add_tunables(Tunables& t, CorrespondenceEvalOptions& o) {
  add_sampling(t, o.sampling, "sampling.");
  add_sdf(t, o.sdf, "sdf.");
  add_local(t, o.signature, "signature.");
  add_tunables(t, o.index, "index.");
}

void add_tunables(Tunables& t, SegmentationOptions& o, const std::string& p) { add_segmentation(t, o, p); }

}  // namespace inspire
