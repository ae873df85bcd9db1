// Merging of adjacent sample clusters whose union is about as convex as the clusters themselves
// (Chaudhuri & Koltun 2010, section 3.1), with the concavity of approximate convex decomposition
// (Lien and Amato 2007: how deep samples lie inside their convex hull). Greedy agglomeration,
// the most convex union first.
//
// "About as convex" is measured by these terms, combined linearly into one merge cost:
//  - junction concavity: the concavity gained when the samples near the common boundary of A and
//    B (within junction_radius) are taken together instead of separately; a crease where a limb
//    meets a body makes it positive, a boundary across a smooth or bent tube keeps it ~0;
//  - global concavity: concavity(A u B) - max(concavity(A), concavity(B)) (the paper's test).
// How well each separates same-part from different-part neighbours:
// docs/experiments/segmentation.md#merge-measures.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "geometry/ray_scene.h"
#include "segmentation/sample_graph.h"

namespace inspire {

struct ConvexityMergeOptions {
  // Merge while the best pair's cost is below this. Chosen together with the finer branch
  // split of SegmentationOptions::branch_persistence, which it rejoins where spurious
  // (measured: docs/experiments/segmentation.md#merge-threshold).
  float threshold = 3.5f;
  float visibility_weight = 6.1f;    // cost per unit of chord-visibility loss (0..1); needs a scene
  float global_visibility_weight = 3.0f;  // the same over whole clusters (not only the junction)
  float junction_weight = 410.0f;    // cost per unit of junction concavity (unit-cube lengths)
  float global_weight = 295.0f;      // cost per unit of global concavity gain (unit-cube lengths)
  float sdf_weight = 0.84f;          // cost per unit of |log(mean SDF of A / mean SDF of B)|
  int chords = 64;                   // chords tested between two clusters (half as many within each)
  float junction_radius = 0.08f;     // neighbourhood of the common boundary (unit cube)
  bool facing = true;                // count only depths facing the hull (thin shells are not dents)
  bool use_max = false;              // compare the union with max(parts) (paper) instead of their weighted mean
  int min_cluster_samples = 8;       // clusters smaller than this first join their best-linked neighbour
  int min_shared_edges = 2;          // clusters are adjacent when joined by at least this many local edges
  int max_hull_points = 250;         // point sets are subsampled (evenly, deterministic) for hulls
  // The merge stops when this many clusters are left (not in the paper): a shape the cut split
  // is never merged back into one piece (measured:
  // docs/experiments/segmentation.md#merge-min_clusters).
  int min_clusters = 2;
};

struct ConvexityMergeResult {
  std::vector<int> cluster;  // N merged cluster ids, 0..num_clusters-1
  int num_clusters = 0;
  int merges = 0;            // convexity merges performed (small-cluster absorptions excluded)
};

// Concavity of the samples `subset` of P: mean depth inside their convex hull (0 when flat or
// fewer than 4 points). Subsampled evenly to max_points.
// With `normals` (N by 3, outward), only depths of samples facing their nearest hull facet count
// (see ConvexHull::facing_depth).
double cluster_concavity(const MatX3f& P, const std::vector<int>& subset, int max_points = 400,
                         const MatX3f* normals = nullptr);

// Joins every cluster with fewer than `min_samples` samples to the adjacent cluster sharing the
// most graph edges with it (smallest first); clusters with no neighbour stay. Labels are then
// renumbered 0..L-1; returns L.
int absorb_small_clusters(const SampleGraph& graph, std::vector<int>& labels, int min_samples);

// The ACD split: clusters are cut into the connected pieces that remain when local-graph edges
// folding concavely (bend > max_bend) are removed; pieces under min_samples then rejoin their
// best-linked neighbour. Returns the new labels (0..L-1).
std::vector<int> split_at_creases(const SampleGraph& local, const std::vector<int>& clusters, float max_bend, int min_samples);

// Branch split for uniform-thickness branching clusters (a plier's handles and jaws, which
// neither SDF nor creases separate): within each cluster, geodesic distance (over `local`) from
// the cluster's geodesic centre; the split tree of its superlevel sets (elder rule) gives one
// branch per protrusion, and every branch of persistence >= min_persistence (unit-cube length)
// and >= min_samples samples becomes a cluster of its own. Spurious splits (a tube cut at its
// middle) are left to the convexity merge to rejoin. Returns new labels (0..L-1).
std::vector<int> split_branches(const SampleGraph& local, const std::vector<int>& clusters, float min_persistence,
                                int min_samples);

// Precondition: `local` is a short-range graph over samples.P (e.g. 10 mutual neighbours, no
// SDF) whose edges carry bends (outward samples.N); `clusters` has one id per sample (any ints).
// `scene` (of the mesh the samples lie on, same coordinates) enables the chord-visibility term;
// null skips it.
ConvexityMergeResult convexity_merge(const SampleSet& samples, const SampleGraph& local, const std::vector<int>& clusters,
                                     const ConvexityMergeOptions& options = {}, const RayScene* scene = nullptr);

}  // namespace inspire
