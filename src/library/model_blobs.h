// What a library model stores, by blob kind: the encoding of ShapeAnalysis in the store.
#pragma once

#include "library/analyze.h"
#include "library/store.h"

namespace inspire {

// Blob kinds written by the indexer.
inline constexpr const char* kBlobD3 = "d3";            // Signature::to_bytes of the D3 pyramid
inline constexpr const char* kBlobD2 = "d2";            // Signature::to_bytes of the D2 pyramid
inline constexpr const char* kBlobSamples = "samples";  // samples_to_bytes (with SDF)
inline constexpr const char* kBlobLocalRecipe = "local_recipe";  // LocalRecipe::to_bytes: the local
                                                         // signatures are made from the samples
inline constexpr const char* kBlobLocal = "local";      // LocalSignatures::to_bytes (libraries before
                                                         // local_recipe; still read, replaced by `inspire index`)
inline constexpr const char* kBlobSegments = "segments";  // segment_labels_to_bytes (faces, samples)
inline constexpr const char* kBlobRemoval = "removal";    // RemovalSignatures::to_bytes (library/removal_d3.h)
inline constexpr const char* kBlobPanorama = "panorama";  // Panorama::to_bytes (descriptors/panorama.h)

// The blobs of one analyzed shape.
BlobMap model_blobs(const ShapeAnalysis& analysis);

}  // namespace inspire
