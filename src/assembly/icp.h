// Trimmed iterative closest point with optional uniform scale (Besl and McKay 1992; trimming
// after Chetverikov et al. 2002; scale by Umeyama 1991): refines a coarse alignment when one
// shape covers only part of the other (the query lacks the suggested part, or has more).
#pragma once

#include <Eigen/Core>

#include "core/mesh.h"
#include "geometry/knn.h"

namespace inspire {

struct IcpOptions {
  int max_iterations = 30;     // at most this many closest-point / fit rounds
  float trim = 0.85f;          // each round fits the closest `trim` share of the correspondences
  float max_distance = 0.08f;  // pairs farther apart than this (target units) are ignored
  bool allow_scale = true;     // fit a uniform scale too
  float tolerance = 1e-5f;     // stop when the transform changes by less than this
  float inlier_distance = 0.02f;  // distance (target units) under which a target point counts as matched
};

struct IcpResult {
  Eigen::Matrix4f transform = Eigen::Matrix4f::Identity();  // source coordinates -> target
  float rms = 0;               // RMS distance of the trimmed pairs after the last round (target units)
  float inlier_fraction = 0;   // share of target points within inlier_distance of the source
  int iterations = 0;
  bool converged = false;      // stopped by tolerance, not by max_iterations
};

// Refines `initial` so that transform * source ~ target: every target point is paired with its
// nearest transformed source point (the target may be the partial one). `source_index` is a
// k-d tree over `source` (built once, reused for many starts). With `target_normals` (N by 3
// unit normals of the target, sign irrelevant) each round minimizes point-to-plane distances,
// linearized in rotation, translation and log-scale (Chen and Medioni 1992, plus scale), which
// converges in a few rounds where point-to-point slides; without, point-to-point (Umeyama).
IcpResult icp(const MatX3f& source, const KnnIndex& source_index, const MatX3f& target,
              const Eigen::Matrix4f& initial, const IcpOptions& options = {},
              const MatX3f* target_normals = nullptr);
// Convenience: builds the tree.
IcpResult icp(const MatX3f& source, const MatX3f& target, const Eigen::Matrix4f& initial,
              const IcpOptions& options = {}, const MatX3f* target_normals = nullptr);

}  // namespace inspire
