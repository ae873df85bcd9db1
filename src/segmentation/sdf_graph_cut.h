// SDF-level clustering of the sample graph (Shapira, Shamir and Cohen-Or, "Consistent mesh
// partitioning and skeletonisation using the shape diameter function", Visual Computer 2008,
// carried from mesh faces to the sample graph as in Chaudhuri & Koltun 2010, section 3.1):
// a 1-D Gaussian mixture over log-normalized SDF gives k thickness levels, alpha-expansion on the
// graph assigns each sample a level (data term: -log posterior; smoothness: Potts, cheaper
// across SDF jumps and across creases), and connected runs of one level are the clusters.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "segmentation/sample_graph.h"

namespace inspire {

struct SdfGraphCutOptions {
  int levels = 7;            // GMM components (Shapira et al.: 5; no figure for 7 recorded, see
                             // docs/experiments/segmentation.md#graph-cut-levels)
  float log_alpha = 4.0f;    // SDF normalization log(1 + alpha x) / log(1 + alpha) (Shapira et al.: 4)
  float smoothness = 0.25f;  // lambda: weight of the Potts term relative to the data term (per edge)
  float sdf_sigma = 0.1f;    // edges whose normalized-SDF jump exceeds ~sigma are cheap to cut
  float crease_weight = 1.0f;  // 0: ignore normals; 1: edges across sharp normal turns cost less
  int em_iterations = 60;    // EM iterations for the mixture
  // Alpha-expansion sweeps at most (it stops earlier when a sweep gains nothing; measured:
  // docs/experiments/segmentation.md#graph-cut-max_cycles).
  int max_cycles = 6;
  double min_cycle_gain = 0;  // alpha-expansion stops after a sweep gaining less than this share of the energy
  // Per-sample mirror partner (from symmetry.h) or empty: the data terms of mirrored samples
  // are averaged so that the cut is symmetric.
  const std::vector<int>* mirror = nullptr;
};

// 1-D Gaussian mixture, components sorted by mean.
struct Gmm1d {
  std::vector<double> weight, mean, var;
  // Posterior probabilities of each component at x (k values summing to 1).
  std::vector<double> posterior(double x) const;
};

struct SdfGraphCutResult {
  std::vector<int> level;    // N: GMM level of each sample after the cut (0 = thinnest)
  std::vector<int> cluster;  // N: connected component of its level in the graph
  int num_clusters = 0;
  Gmm1d gmm;
  std::vector<float> nsdf;   // N: the log-normalized SDF the mixture was fitted to, in [0, 1]
};

// Fits a k-component mixture to x by EM (deterministic quantile initialization).
// Fewer components are used when there are fewer distinct values.
Gmm1d fit_gmm_1d(const std::vector<float>& x, int k, int iterations = 60);

// Robust log normalization of SDF values to [0, 1]: the 1st to 99th percentile range is mapped
// to [0, 1], clamped, then log(1 + alpha x) / log(1 + alpha). Non-finite values map to 0.
std::vector<float> normalize_sdf(const std::vector<float>& sdf, float log_alpha);

// Precondition: graph built over `samples`; samples.sdf empty (one level) or of length N.
SdfGraphCutResult sdf_graph_cut(const SampleSet& samples, const SampleGraph& graph, const SdfGraphCutOptions& options = {});

}  // namespace inspire
