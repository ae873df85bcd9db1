// Area-uniform random sampling of a triangle soup's surface.
#pragma once

#include <cstdint>

#include "core/mesh.h"

namespace inspire {

struct SampleSurfaceOptions {
  int count = 3000;          // number of samples N (the paper's default)
  std::uint64_t seed = 1;    // RNG seed: same mesh, same seed, same samples
};

// Draws `count` points uniformly by area over the faces of `mesh` (zero-area faces are never
// chosen), each with its face's unit normal (as oriented in the file) and face index.
// Returns an empty SampleSet when the mesh has zero total area. `sdf` is left empty.
SampleSet sample_surface(const Mesh& mesh, const SampleSurfaceOptions& options = {});

// Unit normals of every face, F by 3 (zero vector for degenerate faces).
MatX3f face_normals(const Mesh& mesh);

// Area of every face.
std::vector<float> face_areas(const Mesh& mesh);

// The samples `idx` of `samples`, in that order: positions, normals, faces and (when present)
// SDF values. Precondition: every index is in [0, samples.size()).
SampleSet sample_subset(const SampleSet& samples, const std::vector<int>& idx);

}  // namespace inspire
