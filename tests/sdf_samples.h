// Header-only helper of the tests and the benchmarks that need the descriptors library (the
// tests' compiled helpers, test_util, link only the core): samples with the real SDF step.
#pragma once

#include <cstdint>

#include "core/mesh.h"
#include "descriptors/shape_diameter.h"
#include "sampling/sample_surface.h"

namespace inspire::test {

// `n` area-uniform samples of `mesh` (seeded), with the SDF of the index step computed on the
// calling thread.
inline SampleSet sdf_samples(const Mesh& mesh, int n, std::uint64_t seed = SampleSurfaceOptions{}.seed) {
  SampleSurfaceOptions so;
  so.count = n;
  so.seed = seed;
  SampleSet s = sample_surface(mesh, so);
  ShapeDiameterOptions sdo;
  sdo.parallel = false;
  compute_shape_diameter(mesh, s, sdo);
  return s;
}

}  // namespace inspire::test
