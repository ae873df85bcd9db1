// Rand Index error between two segmentations of the same mesh (Chen, Golovinskiy and
// Funkhouser, "A Benchmark for 3D Mesh Segmentation", SIGGRAPH 2009).
#pragma once

#include <span>
#include <vector>

namespace inspire {

// 1 - RI, where RI is the fraction of unordered pairs of distinct faces on which the two
// labelings agree (both same segment, or both different segments); faces are unweighted.
// `a` and `b` hold one segment label per face (any int values, need not be dense).
// Computed from the contingency table in O(F + nonzero cells) time:
//   error = [sum_i C(a_i,2) + sum_j C(b_j,2) - 2 sum_ij C(n_ij,2)] / C(F,2),
// as the benchmark's EvaluateRandIndex does (it divides by F * floor((F-1)/2), which differs
// from C(F,2) by less than 1/F relative; we use the exact pair count).
// Result in [0, 1]; 0 for F < 2. Throws InputError when the lengths differ.
double rand_index_error(std::span<const int> a, std::span<const int> b);

// Mean of rand_index_error(labels, r) over the references (the benchmark's per-model figure
// against several human segmentations). Throws InputError when `references` is empty or a
// length differs.
double rand_index_error_mean(std::span<const int> labels, const std::vector<std::vector<int>>& references);

}  // namespace inspire
