// The library as the suggestion engine needs it: per model, the samples, their local
// signatures and the segmentation, next to the retrieval index. Loaded once, queried many
// times.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "descriptors/local_signature.h"
#include "library/library_index.h"
#include "library/store.h"

namespace inspire {

// One library model's data for suggestions. A value type.
struct SuggestionModel {
  SampleSet samples;                  // N samples, unit cube, with SDF
  LocalSignatures local;              // N local signatures (descriptors/local_signature.h)
  std::vector<int> face_segment;      // F segment labels of the model's faces
  std::vector<int> sample_segment;    // N segment labels of the samples
  int num_segments = 0;
  std::vector<float> segment_share;   // per segment: share of the model's surface (sample share)
};

// Owns all models' data; immutable after construction, so const methods are safe from
// several threads at once.
class SuggestionLibrary {
 public:
  // Loads every model that has samples, local signatures and segments (models indexed before
  // segmentation existed are skipped and counted in skipped()). Throws InputError naming the
  // model when a blob is damaged.
  static SuggestionLibrary load(const LibraryStore& store);
  // From data in memory (evaluation); models[i] belongs to index.models()[i].
  SuggestionLibrary(LibraryIndex index, std::vector<SuggestionModel> models);

  const LibraryIndex& index() const { return index_; }
  const SuggestionModel& model(int i) const { return models_[static_cast<std::size_t>(i)]; }
  int size() const { return index_.size(); }
  int skipped() const { return skipped_; }

 private:
  LibraryIndex index_;
  std::vector<SuggestionModel> models_;
  int skipped_ = 0;
};

// Fills num_segments and segment_share from sample_segment.
void finish_segment_stats(SuggestionModel& m);

}  // namespace inspire
