// Segmentation of a library model into components (Chaudhuri & Koltun 2010, section 3.1):
// sample graph in (x, y, z, c * SDF) -> SDF-level graph cut -> convexity merge -> reflective
// symmetry -> labels carried to faces and regularized; a model made of separate shells is then
// segmented along them (segmentation/shell_parts.h, issue 30).
#pragma once

#include <vector>

#include "core/mesh.h"
#include "segmentation/convexity_merge.h"
#include "segmentation/face_graph.h"
#include "segmentation/face_transfer.h"
#include "segmentation/sample_graph.h"
#include "segmentation/sdf_graph_cut.h"
#include "segmentation/shell_parts.h"
#include "segmentation/symmetry.h"

namespace inspire {

struct SegmentationOptions {
  SampleGraphOptions graph;      // k = 40 mutual neighbours (paper), c = graph.sdf_weight
  // Short-range graph for creases and cluster adjacency in the merge (k = 40 neighbourhoods
  // reach ~0.1 of the unit cube at 3000 samples and jump over creases).
  SampleGraphOptions local_graph{10, 0.0f, true, 3};
  SdfGraphCutOptions cut;        // GMM levels and smoothness of the first partition
  // Clusters of the cut are first split where local edges fold concavely beyond this bend (the
  // ACD half of the paper's SDF + ACD combination); > 2 disables the split.
  float crease_split_bend = 0.08f;
  // Clusters are also split into geodesic branches (protrusions) of at least this persistence
  // (unit cube; <= 0 disables), for branching tubes of one thickness. Chosen together with the
  // merge threshold (ConvexityMergeOptions::threshold), by part overlap with the label pieces
  // and part completion (measured: docs/experiments/segmentation.md#branch-persistence).
  float branch_persistence = 0.06f;
  int normal_smoothing = 0;      // normals averaged over this many neighbours before bends (0: off)
  ConvexityMergeOptions merge;   // convexity test of the merge step
  bool use_symmetry = true;      // detect a global reflective plane and respect it
  SymmetryOptions symmetry;
  FaceGraphOptions face_graph;   // welding used for face adjacency
  FaceTransferOptions transfer;  // face vote, boundary regularization, slivers
  bool symmetric_face_vote = true;  // with a symmetry plane, faces also vote through their mirror image
  // Clusters holding less than this share of the samples join their best-linked neighbour
  // before labels go to faces (tiny segments cost Rand index and help no suggestion).
  float min_segment_fraction = 0.005f;
  ShellPartsOptions shells;      // segments along the model's separate shells (shell_parts.h)
};

struct SegmentStats {
  int faces = 0;
  int samples = 0;
  double area = 0;                // in the mesh's units
  Vec3 centroid = Vec3::Zero();   // area-weighted centroid of its faces, mesh units
  float mean_sdf = 0;             // mean SDF of its samples (0 when none)
};

// Wall seconds of each stage (one call, whatever threads it used).
struct SegmentationTimings {
  double face_graph = 0, sample_graph = 0, symmetry = 0, graph_cut = 0, merge = 0, transfer = 0, total = 0;
};

struct SegmentationResult {
  std::vector<int> face_segment;    // F labels in [0, num_segments)
  int num_segments = 0;
  std::vector<int> sample_segment;  // N labels: the segment of each sample's face
  std::vector<SegmentStats> segments;  // num_segments entries
  SymmetryPlane symmetry;           // plane in the mesh's units (found = false when none)
  int clusters_after_cut = 0;       // diagnostics: clusters out of the graph cut
  int clusters_after_merge = 0;     //   and after the convexity merge
  int graph_edges = 0;
  int shells = 0;                   // connected shells of the mesh
  bool shell_parts = false;         // the segments follow the shells (segmentation/shell_parts.h)
  SegmentationTimings timings;
};

// Segments `mesh` using its surface samples with SDF (samples.sdf of length N; an empty sdf
// segments by geometry alone). Samples must lie on the mesh in the same coordinates with
// samples.face naming their faces; any scale is fine (work is done in the unit cube of the
// mesh's bounding box). Throws InputError on inconsistent input (sample face out of range,
// array length mismatch, NaN or infinite coordinates, bad vertex index). A mesh with no faces
// gives an empty result; no samples gives one segment.
SegmentationResult segment_mesh(const Mesh& mesh, const SampleSet& samples_with_sdf,
                                const SegmentationOptions& options = {});

}  // namespace inspire
