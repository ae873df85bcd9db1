// Helpers shared by the benchmarks (header-only). The benchmarks also link the tests' helpers
// (tests/test_util.h): test::lpsb_dir() finds the unpacked LPSB data ($INSPIRE_LPSB_DIR, else
// <build>/data/lpsb).
#pragma once

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <random>

#include "core/mesh.h"
#include "descriptors/shape_diameter.h"
#include "geometry/normalize.h"
#include "io/load_mesh.h"
#include "sampling/sample_surface.h"
#include "sdf_samples.h"
#include "test_util.h"

namespace inspire::bench {

using test::lpsb_dir;

// `n` area-uniform samples of a mesh file in the unit cube, with the SDF of the real index step
// computed on one thread.
inline SampleSet file_samples(const std::filesystem::path& file, int n = 3000) {
  Mesh mesh = load_mesh(file).mesh;
  normalize_to_unit_cube(mesh);
  return test::sdf_samples(mesh, n);
}

// A synthetic stand-in for real samples: n points on a closed blob around the cube's centre
// (radius `radius` + `lumps` * sin(5x) cos(3y) along each direction), an SDF that varies over it,
// and the normals of every `flip_every`-th sample flipped (0: none), as on a polygon soup.
inline SampleSet blob_samples(int n, std::uint64_t seed, float radius, float lumps, int flip_every) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0, 1);
  SampleSet s;
  s.P.resize(n, 3);
  s.N.resize(n, 3);
  s.face.assign(static_cast<size_t>(n), 0);
  s.sdf.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    Vec3 d(g(rng), g(rng), g(rng));
    d.normalize();
    const float r = radius + lumps * std::sin(5 * d.x()) * std::cos(3 * d.y());
    s.P.row(i) = (Vec3(0.5f, 0.5f, 0.5f) + r * d).transpose();
    s.N.row(i) = (flip_every > 0 && i % flip_every == 0 ? -d : d).transpose();
    s.sdf[static_cast<size_t>(i)] = 0.2f + 0.1f * d.z();
  }
  return s;
}

}  // namespace inspire::bench
