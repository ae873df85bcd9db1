// The sample graph of Chaudhuri & Koltun 2010, section 3.1: surface samples joined when each is
// among the other's k nearest neighbours in the 4-D feature space (x, y, z, c * SDF).
#pragma once

#include <vector>

#include "core/mesh.h"

namespace inspire {

struct SampleGraphOptions {
  int k = 40;               // neighbours per sample (paper: 40)
  // c: weight of the SDF coordinate. The SDF arrives normalized to [0, 1] by the shape diameter
  // and positions are in the unit cube, so c = 1 makes thickness differences count like
  // distances. SegmentationOptions::graph keeps this default (no measurement of it recorded:
  // docs/experiments/segmentation.md#sample-graph-sdf_weight).
  float sdf_weight = 1.0f;
  bool mutual = true;       // join only mutual k-nearest neighbours (paper); false: either way
  // Samples left with fewer than this many mutual neighbours (outliers, specks) are also joined
  // to their nearest ones so that none is isolated (not in the paper; an isolated sample would
  // otherwise become a segment of its own).
  int min_degree = 3;
};

// An undirected edge between samples a < b.
struct SampleGraphEdge {
  int a = 0;
  int b = 0;
  float feature_dist = 0;  // Euclidean distance in (x, y, z, c * sdf)
  float spatial_dist = 0;  // Euclidean distance in (x, y, z)
  // Normal turn along the edge, (n_a - n_b) . (x_b - x_a) / |x_b - x_a| in [-2, 2]: > 0 concave,
  // < 0 convex, 0 flat; meaningful when the sample normals point outward (0 without normals).
  float bend = 0;
};

// Undirected graph over N samples, edges listed once (a < b, sorted) plus CSR adjacency.
// A value type; safe for concurrent reads.
struct SampleGraph {
  int num_nodes = 0;
  std::vector<SampleGraphEdge> edges;
  std::vector<int> offset;    // N + 1 entries: node i's incident edges are [offset[i], offset[i+1])
  std::vector<int> adj;       // neighbour of each incident entry
  std::vector<int> adj_edge;  // index into `edges` of each incident entry
  float mean_spatial_edge = 0;  // mean spatial edge length (a sample-spacing scale)

  int degree(int i) const { return offset[static_cast<size_t>(i) + 1] - offset[static_cast<size_t>(i)]; }
};

// Builds the graph from samples.P (N by 3, unit cube) and samples.sdf (N values, or empty: then
// the graph is purely spatial). Throws InputError when sdf is neither empty nor of length N, or
// k < 1. Duplicate samples are fine (zero-length edges).
SampleGraph build_sample_graph(const SampleSet& samples, const SampleGraphOptions& options = {});

// Builds a graph from explicit undirected edges (a != b, in range; duplicates merged). Spatial
// and feature lengths are taken from `positions` (N by 3) when given, else 0.
SampleGraph graph_from_edges(int num_nodes, const std::vector<std::pair<int, int>>& edges,
                             const MatX3f* positions = nullptr);

// Normals averaged over each sample's k nearest samples (Gaussian weights by distance, sigma =
// mean neighbour distance), renormalized; suppresses tessellation noise in bends. N by 3 unit
// rows (a sample whose average cancels keeps its own normal).
MatX3f smooth_normals(const MatX3f& P, const MatX3f& N, int k);

// Connected components of the subgraph keeping only edges whose two ends have the same label.
// Returns one component id per node (0..count-1, numbered by first node) and sets *count.
std::vector<int> label_components(const SampleGraph& graph, const std::vector<int>& labels, int* count = nullptr);

// Renumbers labels to 0..L-1 in order of first appearance; returns L.
int compact_labels(std::vector<int>& labels);

}  // namespace inspire
