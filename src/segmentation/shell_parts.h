// Segments from the artist's structure (issue 30): a model made of separate shells (a game
// asset's hull, wings, guns and engines, a CAD model's pieces) is segmented along its shells, not
// across them. Shells of at least min_shell_share of the area are parts; smaller ones join the
// part they are closest to (contact), preferring one of their own scene-graph node when the file
// has several; a shell that is itself one large piece (organic_share: a character's body) keeps
// the SDF segments of the paper's method inside it. A model that is one shell (with crumbs), or a
// soup of fragments whose larger shells cover too little of it, keeps the SDF segments whole.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "segmentation/face_graph.h"

namespace inspire {

struct ShellPartsOptions {
  bool enabled = true;            // follow the shells where the model is made of several
  float min_shell_share = 0.01f;  // shells below this share of the area join the nearest larger shell
  float min_coverage = 0.8f;      // the larger shells must cover this share of the area (else a soup of fragments)
  int max_parts = 40;             // more larger shells than this: fragments, the SDF segments stay
  float organic_share = 0.4f;     // a shell at least this large keeps its SDF segments inside it
  float min_sdf_share = 0.05f;    // SDF segments below this share of such a shell join its largest one
  float node_slack = 2.0f;        // a small shell joins a shell of its own node when that one is
                                  // no farther than this times the nearest one
};

struct ShellPartsResult {
  std::vector<int> face_segment;  // F labels in [0, num_segments) (the SDF ones when not applied)
  int num_segments = 0;
  bool applied = false;           // false: the model kept its SDF segments
  int shells = 0;                 // connected shells of the mesh (FaceGraph pieces)
  int parts = 0;                  // shells of at least min_shell_share
};

// `graph` is build_face_graph(mesh) (its pieces are the shells); `sdf_face_segment` the SDF
// segmentation of the same faces (F labels >= 0). mesh.face_node, when it has F entries, names
// each face's scene-graph node. Distances are in the mesh's units (any scale).
ShellPartsResult shell_parts(const Mesh& mesh, const FaceGraph& graph, const std::vector<int>& sdf_face_segment,
                             const ShellPartsOptions& options = {});

// How the faces of each shell fall into segments: the share of shells of at least `min_share`
// of the area whose largest segment holds less than 90% of the shell's area (a shell split
// between segments). `shells`, when given, receives the number of such shells.
double split_shell_share(const FaceGraph& graph, const std::vector<int>& face_segment, double min_share, int* shells = nullptr);

}  // namespace inspire
