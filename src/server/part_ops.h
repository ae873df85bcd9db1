// What the server does to a suggested part once the artist adds it: initial placement on the
// query (paper section 4.2: align the query with the suggestion's source model, carry the
// part over), and the optional gluing, mirroring and remeshing. This file is the one place
// where the server calls the assembly area (src/assembly); everything else in src/server
// sees only these functions.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace inspire {

struct PartPlacementInput {
  const Mesh* query = nullptr;             // the query (or composite), original units
  const SampleSet* query_samples = nullptr;  // its samples, unit-cube coordinates (may be null)
  Similarity query_to_unit;                // query original units -> its unit cube
  const Mesh* source = nullptr;            // the suggestion's library model, its original units
  const SampleSet* source_samples = nullptr;  // its samples, unit-cube coordinates (may be null)
  Similarity source_to_unit;               // source original units -> its unit cube
  std::vector<int> faces;                  // the suggestion's faces in `source`
};

struct PartPlacementResult {
  Eigen::Matrix4f source_to_query = Eigen::Matrix4f::Identity();  // source units -> query units
  std::string method;                      // how it was found ("unit-cube", "4pcs", ...)
};

// Initial placement of a suggested part on the query.
PartPlacementResult place_part(const PartPlacementInput& in);

struct PartFinishOptions {
  bool glue = false;    // pull vertices near the query onto its surface (paper 4.2)
  bool mirror = false;  // add the reflection of the part across the query's symmetry plane
  bool remesh = false;  // re-tessellate the part to the query's edge length
};

struct PartFinishResult {
  Mesh mesh;            // the part (and its mirror copy), query units
  std::vector<std::string> notes;  // e.g. "remesh is not available in this build"
};

// Applies glue / mirror / remesh to `part` (already placed, query units) against `query`.
PartFinishResult finish_part(const Mesh& part, const Mesh& query, const PartFinishOptions& options);

// Concatenation of meshes into one soup (face_node keeps one node per input).
Mesh concat_meshes(const std::vector<const Mesh*>& meshes, const std::vector<std::string>& names);

}  // namespace inspire
