// Automatic placement of a suggestion on the query (paper section 4.2): the query is aligned with
// the library model the suggestion came from, and the suggested part is carried over with that
// transform. When both shapes have a reflective symmetry plane the faster variant of the paper is
// tried first (planes aligned, then two widely separated points fix the rest); otherwise, or when
// it scores poorly, 4-PCS (Aiger et al. 2008) with uniform scale; every hypothesis is refined by
// trimmed ICP with scale. Seeded; deterministic for a given seed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "assembly/four_pcs.h"
#include "assembly/icp.h"
#include "core/mesh.h"
#include "segmentation/symmetry.h"

namespace inspire {

struct PlacementOptions {
  int samples = 2000;             // area-uniform samples per shape (ICP and confidence)
  std::uint64_t seed = 1;         // seeds sampling and 4-PCS
  bool exclude_part = true;       // align the query with the source model minus the part (the
                                  // query lacks it)
  bool use_symmetry = true;       // try the symmetry-plane variant when both shapes are symmetric
  SymmetryOptions symmetry{.refine_iterations = 4, .max_points = 300};  // plane detection (unit cube of each
                                  // shape); fewer points and refinements than segmentation's
                                  // defaults: 85 -> ~15 ms per shape
  FourPcsOptions four_pcs;        // coarse alignment (unit cube of the query)
  IcpOptions icp;                 // refinement (unit cube of the query)
  bool point_to_plane = true;     // ICP on query normals; point-to-point slides on smooth bodies
                                  // (LPSB placement test: 86/100 point-to-point -> 98-99/100)
  int refine_candidates = 4;      // coarse hypotheses refined by ICP (on icp_points query samples)
  int icp_points = 500;           // query samples used by the first ICP of each hypothesis
  int polish_candidates = 3;      // refined hypotheses polished on every sample and reported
  int symmetry_pairs = 6;         // widely separated query point pairs tried by the symmetry variant
  float accept_confidence = 0.9f; // a symmetry-variant result at least this good skips 4-PCS
  float min_confidence = 0.5f;    // below: result.confident = false (the caller must not trust it)
  float ambiguity = 0.05f;        // refined alternatives within this confidence of the best, with
                                  // a different pose, make the result ambiguous
};

// One placement hypothesis.
struct PlacementCandidate {
  Eigen::Matrix4f transform = Eigen::Matrix4f::Identity();  // source model's original coordinates
                                                            // -> query's original coordinates
  float confidence = 0;  // share of query samples within icp.inlier_distance of the aligned model,
                         // or of the aligned model's samples on the query when that is larger
                         // (the query may hold more than the model); in [0, 1]
  float rms = 0;         // ICP residual, share of the query's bounding-box diagonal
  std::string method;    // "symmetry" or "4pcs"
};

struct PlacementResult {
  Eigen::Matrix4f transform = Eigen::Matrix4f::Identity();  // best candidate's transform
                                                            // (source original -> query original)
  float confidence = 0;      // in [0, 1], of the best candidate
  bool confident = false;    // confidence >= min_confidence; false means "place it by hand"
  bool ambiguous = false;    // another pose scored almost as well (see candidates)
  std::vector<PlacementCandidate> candidates;  // best first, distinct poses, >= 1 unless failed
  std::string method;        // of the best candidate ("symmetry", "4pcs"; "none" when failed)
  std::string message;       // human-readable reason when not confident or ambiguous
  Mesh part;                 // the part's faces of source_model, moved by `transform`
  double seconds = 0;        // wall time
};

// Places the part made of `part_faces` of `source_model` on `query`. Both meshes in their
// original units and orientations (anything load_mesh returns); the transform maps the source
// model's coordinates to the query's. Throws InputError for an empty mesh, a face index outside
// source_model, or an empty part. Never returns a silent identity: when alignment fails the
// result has confident = false, a message, and the best (possibly poor) guess.
PlacementResult place_suggestion(const Mesh& query, const Mesh& source_model, const std::vector<int>& part_faces,
                                 const PlacementOptions& options = {});

// Aligns source to query without a part (both original units): the same as place_suggestion
// with an empty part (result.part empty). Throws InputError for an empty mesh.
PlacementResult align_models(const Mesh& query, const Mesh& source_model, const PlacementOptions& options = {});

// The part of `source_model` made of `part_faces`, moved by `transform` (source -> query).
Mesh transformed_part(const Mesh& source_model, const std::vector<int>& part_faces, const Eigen::Matrix4f& transform);

}  // namespace inspire
