#include "library/model_blobs.h"

#include "sampling/sample_blob.h"

namespace inspire {

BlobMap model_blobs(const ShapeAnalysis& a) {
  BlobMap b;
  b[kBlobD3] = a.d3.to_bytes();
  b[kBlobD2] = a.d2.to_bytes();
  b[kBlobSamples] = samples_to_bytes(a.samples);
  if (!a.local_recipe.empty()) b[kBlobLocalRecipe] = a.local_recipe.to_bytes();
  if (!a.segments.face_segment.empty()) b[kBlobSegments] = segment_labels_to_bytes(a.segments);
  if (!a.removal.d3.empty()) b[kBlobRemoval] = a.removal.to_bytes();
  if (!a.panorama.empty()) b[kBlobPanorama] = a.panorama.to_bytes();
  return b;
}

}  // namespace inspire
