// Isotropic remeshing of a suggested part to the query's tessellation (asked for by the paper's
// users, section 4.3): split long edges, collapse short ones, flip toward valence 6, relax
// tangentially, project back (Botsch and Kobbelt 2004), through CGAL's
// Polygon_mesh_processing::isotropic_remeshing. Triangle soups are first oriented and made
// manifold (CGAL polygon-soup repair), so any part a library model gives can be remeshed.
#pragma once

#include "core/mesh.h"

namespace inspire {

struct RemeshOptions {
  float target_edge_length = 0;  // absolute edge length; 0: the reference mesh's mean edge length
  int iterations = 3;            // split/collapse/flip/relax rounds (CGAL's default is 1)
  bool protect_boundary = false; // keep border edges as they are (else they are split/collapsed
                                 // along the border too)
};

struct RemeshResult {
  Mesh mesh;                     // remeshed part (one node, "part")
  float target_edge_length = 0;  // what was aimed for
  float mean_edge_before = 0;
  float mean_edge_after = 0;
  double seconds = 0;
};

// Mean length of the mesh's edges (each undirected edge once; 0 without faces).
float mean_edge_length(const Mesh& mesh);

// Remeshes `part` to options.target_edge_length (> 0 required here). Throws InputError for a
// part with no faces or a non-positive target.
RemeshResult remesh(const Mesh& part, const RemeshOptions& options);

// Remeshes `part` so its mean edge length matches `reference`'s (unless target_edge_length is
// set). Throws InputError for empty meshes.
RemeshResult remesh_to_match(const Mesh& part, const Mesh& reference, const RemeshOptions& options = {});

}  // namespace inspire
