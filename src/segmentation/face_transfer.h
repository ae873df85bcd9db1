// Carrying a sample clustering to mesh faces (Chaudhuri & Koltun 2010, section 3.1): each face
// takes the most frequent label of the samples around its centroid, then a regularization pass
// (a graph cut over the dual graph, cheap along creases; Shapira et al. 2008) smooths segment
// boundaries, and small slivers join their neighbours.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "segmentation/face_graph.h"

namespace inspire {

struct FaceTransferOptions {
  int neighbours = 8;            // nearest samples of a face centroid that vote
  float own_sample_weight = 2;   // vote weight of a sample lying on the face itself (others: 1)
  bool regularize = true;        // run the boundary-smoothing graph cut
  // Weight of the boundary term against the vote term, and the dihedral angle (radians) over
  // which a boundary gets cheap: a strong boundary term that follows creases closely (measured:
  // docs/experiments/segmentation.md#face-transfer-smoothness-and-crease_sigma).
  float smoothness = 40.0f;
  float crease_sigma = 0.4f;
  float vote_floor = 0.05f;      // pseudo-count per label in the data term
  float min_region_area = 0.004f;  // label regions below this share of the total area join a neighbour
  bool parallel = true;          // vote over faces with TBB (false: all on the calling thread)
};

// A reflective symmetry for the face vote (see transfer_labels_to_faces): the plane
// normal . x = offset in the samples' coordinates, and the mirror image of every label.
struct FaceVoteMirror {
  Vec3 normal = Vec3::UnitX();   // unit
  float offset = 0;
  std::vector<int> label_map;    // num_labels entries: the label of the mirror image of label l
  float max_dist = 0;            // a reflected centroid farther than this from every sample gets no mirror vote
};

struct FaceTransferResult {
  std::vector<int> face_label;  // F labels in [0, num_labels) (labels of samples, kept as given)
  int unreached_faces = 0;      // faces on pieces no sample lies on (labelled from nearby samples)
  int slivers_removed = 0;      // small regions relabelled
};

// Precondition: `graph` built from `mesh`; samples in the mesh's coordinates, one label per sample
// in [0, num_labels). An empty sample set gives every face label 0.
// With `mirror`, each face also takes the votes of the samples around its reflected centroid,
// each for the mirror image of its label, so that mirror faces get mirror labels even though
// the samples themselves are not placed symmetrically.
FaceTransferResult transfer_labels_to_faces(const Mesh& mesh, const FaceGraph& graph, const SampleSet& samples,
                                            const std::vector<int>& sample_labels, int num_labels,
                                            const FaceTransferOptions& options = {}, const FaceVoteMirror* mirror = nullptr);

// The sliver pass alone: label regions (connected over the dual graph) below `min_area` (absolute)
// take the label they share the longest boundary with; isolated regions keep theirs. Returns the
// number of regions relabelled.
int remove_slivers(const FaceGraph& graph, std::vector<int>& labels, float min_area);

}  // namespace inspire
