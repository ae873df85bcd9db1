#include "suggest/suggestion_library.h"

#include <unordered_map>

#include "core/error.h"
#include "library/model_blobs.h"
#include "sampling/sample_blob.h"
#include "library/segment_labels.h"

namespace inspire {

void finish_segment_stats(SuggestionModel& m) {
  int n = 0;
  for (int s : m.sample_segment) n = std::max(n, s + 1);
  for (int s : m.face_segment) n = std::max(n, s + 1);
  m.num_segments = n;
  m.segment_share.assign(static_cast<std::size_t>(n), 0.0f);
  for (int s : m.sample_segment)
    if (s >= 0) m.segment_share[static_cast<std::size_t>(s)] += 1.0f;
  const float total = static_cast<float>(std::max<std::size_t>(1, m.sample_segment.size()));
  for (float& v : m.segment_share) v /= total;
}

SuggestionLibrary::SuggestionLibrary(LibraryIndex index, std::vector<SuggestionModel> models)
    : index_(std::move(index)), models_(std::move(models)) {
  if (static_cast<int>(models_.size()) != index_.size())
    throw std::invalid_argument("SuggestionLibrary: one model per index entry");
}

SuggestionLibrary SuggestionLibrary::load(const LibraryStore& store) {
  const LibraryIndex all = LibraryIndex::load(store);
  std::vector<ModelRecord> records;
  std::vector<Signature> d3, d2;
  std::vector<SuggestionModel> models;
  int skipped = 0;
  for (int i = 0; i < all.size(); ++i) {
    const ModelRecord& rec = all.models()[static_cast<std::size_t>(i)];
    const auto samples = store.get_blob(rec.id, kBlobSamples);
    const auto local = store.get_blob(rec.id, kBlobLocal);
    const auto segs = store.get_blob(rec.id, kBlobSegments);
    if (!samples || !local || !segs) {
      ++skipped;
      continue;
    }
    SuggestionModel m;
    try {
      m.samples = samples_from_bytes(*samples);
      m.local = LocalSignatures::from_bytes(*local);
      const SegmentLabels labels = segment_labels_from_bytes(*segs);
      m.face_segment = labels.face_segment;
      m.sample_segment = labels.sample_segment;
    } catch (const InputError& e) {
      throw InputError(store.path().string() + ": model " + rec.path + ": damaged data (" + e.what() + ")");
    }
    finish_segment_stats(m);
    records.push_back(rec);
    d3.push_back(all.d3(i));
    d2.push_back(all.d2(i));
    models.push_back(std::move(m));
  }
  SuggestionLibrary lib(LibraryIndex::from_signatures(std::move(records), std::move(d3), std::move(d2)), std::move(models));
  lib.skipped_ = skipped;
  return lib;
}

}  // namespace inspire
