// Panoramic view descriptor: cylindrical depth and orientation projections of a shape around
// its three principal axes, described by rotation-invariant Fourier magnitudes.
//
// Follows Papadakis, Pratikakis, Theoharis and Perantonis, "PANORAMA: A 3D Shape Descriptor
// Based on Panoramic Views for Unsupervised 3D Object Retrieval" (IJCV 2010), sections 3-4,
// without its wavelet part:
//  1. Pose: the principal frame of the surface samples (geometry/principal_frame.h: area-
//     weighted, so soups are fine); the cylinders' radius R and half height are
//     `extent` times the samples' mean distance from their centre.
//  2. For each principal axis a cylinder of `angles` x `heights` cells around it: from each
//     cell (supersampling^2 rays, averaged) a ray is cast from the cylinder wall toward the axis (an Embree ray, geometry/
//     ray_scene.h); the first hit is the surface point farthest from the axis on that line.
//     Two maps: its distance from the axis / R (SDM; 0 when the ray misses), and |cos| of the
//     angle between the ray and the hit face's normal (NDM; face orientation does not matter).
//  3. Each map's 2D DFT (over the angle, periodic, and the height); the magnitudes of the
//     lowest `angular_coefficients` x `axial_coefficients` frequencies. A turn about the axis
//     is a shift of the angle and leaves them unchanged; a flip of the axis or a mirror about
//     it maps frequency (ku, kv) to (ku, -kv), so each coefficient is the mean magnitude of
//     the two: the sign ambiguity of PCA does not matter.
//  4. Magnitudes divided by the cell count, raised to `power`, as one feature vector: 3 axes
//     (largest variance first) x 2 maps x coefficients, compared by the L1 distance (as a
//     similarity, exp(-distance / scale): search/global_index.h).
// Settings chosen on one half of the broad collection: docs/experiments/descriptors.md#panorama.
#pragma once

#include <cstdint>
#include <vector>

#include "core/mesh.h"
#include "geometry/principal_frame.h"
#include "geometry/ray_scene.h"

namespace inspire {

struct PanoramaOptions {
  int angles = 64;                 // cells around each cylinder, in [8, 1024]
  int heights = 32;                // cells along each cylinder's axis, in [4, 1024]
  int supersampling = 2;           // rays per cell along each direction, averaged, in [1, 8]
                                   // (2 measured better than 1: the maps are antialiased)
  int angular_coefficients = 16;   // DFT frequencies kept around the axis, [1, angles / 2]
  int axial_coefficients = 8;      // DFT frequencies kept along the axis, [1, heights / 2]
  float extent = 3.0f;             // cylinder radius and half height in mean sample distances (> 0)
  float power = 0.5f;              // features are magnitude^power, in (0, 1]
  bool operator==(const PanoramaOptions&) const = default;
};

// A shape's panorama features. A value type.
struct Panorama {
  PanoramaOptions options;         // what they were made with
  std::vector<float> features;     // 3 x 2 x angular_coefficients x axial_coefficients, order
                                   // [axis][map][ku][kv]; empty: not made

  bool empty() const { return features.empty(); }
  // Whether two panoramas can be compared (same options that shape the features).
  bool compatible(const Panorama& other) const;

  // Bytes for the library store (little-endian): magic "IPN", version 1, the options (i32 x 5,
  // f32 x 2), u32 count, count f32 features, u64 checksum of everything before it.
  std::vector<std::uint8_t> to_bytes() const;
  // Throws InputError naming the problem for a truncated, corrupted or wrong-version blob.
  static Panorama from_bytes(const std::uint8_t* data, std::size_t size);
  static Panorama from_bytes(const std::vector<std::uint8_t>& b) { return from_bytes(b.data(), b.size()); }
};

// The two maps of the three cylinders: 3 axes x 2 maps (SDM, NDM) x heights x angles values,
// in [0, 1], order [axis][map][height][angle]. `scene` is RayScene(mesh); `frame` the principal
// frame of the shape's surface samples; `parallel`: TBB over the cylinders' rows. Throws
// InputError for bad options or a frame of mean_distance 0.
std::vector<float> panorama_maps(const RayScene& scene, const PrincipalFrame& frame, const PanoramaOptions& options = {},
                                 bool parallel = true);

// The features of maps as panorama_maps makes them for `options`. Throws InputError when the
// size does not fit the options.
std::vector<float> panorama_features(const std::vector<float>& maps, const PanoramaOptions& options = {});

// principal_frame(samples.P), panorama_maps and panorama_features in one. Throws InputError as
// those do.
Panorama compute_panorama(const RayScene& scene, const SampleSet& samples, const PanoramaOptions& options = {},
                          bool parallel = true);

// L1 distance of two compatible panoramas (throws InputError otherwise).
float panorama_distance(const Panorama& a, const Panorama& b);

// Throws InputError naming the first option out of range.
void check_panorama_options(const PanoramaOptions& options);

// Build-once-query-many store of compatible panoramas in one contiguous array, scanned
// linearly per query (4 bytes a feature). add() is not thread-safe; scan() is const and safe
// from several threads at once.
class PanoramaIndex {
 public:
  // Appends a panorama and returns its id (0, 1, ...). Throws InputError when it is empty or
  // not compatible with the first one.
  int add(const Panorama& panorama);
  int size() const { return count_; }
  std::size_t memory_bytes() const { return values_.size() * sizeof(float); }
  // exp(-panorama_distance / distance_scale) of `query` with every stored panorama, in id
  // order, into `out` (size() floats; in (0, 1], 1 when identical). distance_scale > 0. Throws
  // InputError when the query is not compatible.
  void scan(const Panorama& query, float distance_scale, float* out) const;
  std::vector<float> scan(const Panorama& query, float distance_scale) const;

 private:
  Panorama first_;  // options and size every panorama must share
  std::vector<float> values_;
  int count_ = 0;
};

}  // namespace inspire
