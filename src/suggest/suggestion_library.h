// The library as the suggestion engine needs it: per model, the samples, their local
// signatures and the segmentation, next to the retrieval index. Loaded once, queried many
// times.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "descriptors/histogram_pyramid.h"
#include "descriptors/local_recipe.h"
#include "descriptors/local_signature.h"
#include "library/library_index.h"
#include "library/removal_d3.h"
#include "library/store.h"
#include "suggest/consensus.h"

namespace inspire {

// One library model's data for suggestions. A value type.
struct SuggestionModel {
  SampleSet samples;                  // N samples, unit cube, with SDF
  LocalSignatures local;              // N local signatures (descriptors/local_signature.h); empty
                                      // in a lazily loaded library (use SuggestionLibrary::local)
  LocalRecipe local_recipe;           // what makes them from `samples` (read at load); empty for
                                      // a library that stored the signatures themselves
  std::vector<int> face_segment;      // F segment labels of the model's faces
  std::vector<int> sample_segment;    // N segment labels of the samples
  int num_segments = 0;
  std::vector<float> segment_share;   // per segment: share of the model's surface (sample share)
  std::shared_ptr<const RemovalSignatures> removal;  // analyzed or stored removal signatures
                                      // (library/removal_d3.h; null: made on first use); the
                                      // library takes them over: use SuggestionLibrary::removal
};

struct SuggestionLibraryOptions {
  // Make each model's local signatures (10 MB each in memory) from its samples and stored
  // recipe the first time a query needs them (about 40-60 ms of one core; a library that stored
  // the signatures: read and unpacked) instead of all at load time: one query touches 12 to 60 of
  // the library's models, so `inspire suggest` starts in a fraction of the time and memory.
  bool lazy_local = true;
  // Lazily made local signatures kept for later queries, least recently used dropped past this
  // (MB of signature rows; at least the last one made is kept). 1536: about 150 models.
  std::size_t local_cache_mb = 1536;
};

// Owns all models' data (and, when lazy, its own read-only handle on the library file, which
// must stay in place while the library is used). Immutable after construction except for the
// cache of lazily made local signatures (under a mutex, one thread making a given model's), the
// removal signatures and the segment shapes, each made once under std::call_once, and the kept
// model-to-model affinities (under a mutex): every const method is safe from several threads at
// once.
class SuggestionLibrary {
 public:
  // Loads every model that has samples, segments and a local signature recipe (or, from an
  // older library, stored local signatures); models indexed before segmentation existed are
  // skipped and counted in skipped(). A model whose signatures, samples, segments or recipe are
  // damaged is left out and listed in damaged(); damaged removal signatures are made again on
  // first use; lazily read stored local signatures found damaged leave that model without them
  // (local() empty) and list it too. The rest is served.
  static SuggestionLibrary load(const LibraryStore& store, const SuggestionLibraryOptions& options = {});
  // From data in memory (evaluation); models[i] belongs to index.models()[i].
  SuggestionLibrary(LibraryIndex index, std::vector<SuggestionModel> models);
  SuggestionLibrary(SuggestionLibrary&&) noexcept;
  SuggestionLibrary& operator=(SuggestionLibrary&&) noexcept;
  ~SuggestionLibrary();

  const LibraryIndex& index() const { return index_; }
  const SuggestionModel& model(int i) const { return models_[static_cast<std::size_t>(i)]; }
  // The local signatures of model i (when lazy: made on first use, or read from an older
  // library, and kept in the cache of SuggestionLibraryOptions::local_cache_mb). Never null;
  // empty when the model's signatures vanished from the store since load (re-indexed meanwhile)
  // or are damaged (then listed in damaged()). The handle keeps them alive past eviction.
  std::shared_ptr<const LocalSignatures> local(int i) const;
  // Bytes of local signature rows held by the cache (lazy), or by every model (not lazy).
  std::size_t local_bytes() const;
  int size() const { return index_.size(); }
  int skipped() const { return skipped_; }
  // Models passed over for damaged data so far (at load, and found since by local()), each
  // named once. A copy: safe beside queries.
  std::vector<DamagedModel> damaged() const;
  // Models given without removal signatures (a library file indexed before they existed): each
  // costs about 8 ms on the first query; `inspire index` on the library adds them.
  int without_removal() const { return without_removal_; }
  // The removal signatures of model i made with `options` (library/removal_d3.h; the removal
  // cue and partial retrieval of suggest/suggest.h). Those the library file holds are read at
  // load; a model without them gets them made on first use and kept. Options other than the
  // kept ones give a freshly made result, not kept. A shared handle, never null (no copy of the
  // kept signatures). Safe from several threads at once.
  std::shared_ptr<const RemovalSignatures> removal(int i, const RemovalOptions& options) const;
  // Segment correspondence of model a to model b on every stride-th sample (the consensus of
  // suggest/consensus.h), shape_weighted by the two models' segment_shapes with shape_power
  // (> 0; otherwise unweighted): query independent, so made once per (pair, stride,
  // shape_power), together with (b, a) from the same pass, and kept (up to kMaxKeptAffinities
  // pairs; past that made anew each time). Null when either model has no usable local
  // signatures or segments. Safe from several threads at once.
  std::shared_ptr<const SegmentAffinity> affinity(int a, int b, int stride, float shape_power = 0) const;
  // segment_signatures (suggest/segment_signature.h) of model i, one per segment: made on first
  // use and kept (3000 samples in 8 segments: about 8 ms of one core and 57 KB serialized,
  // signature_bench BM_SegmentShapes). Safe from several threads at once.
  const std::vector<Signature>& segment_shapes(int i) const;
  // Makes the models' local signatures and segment shapes now (what a query would otherwise
  // wait for on its first use of the model), model by model in index order while the cache has
  // room (so a large library's warm memory stays within its budget), calling keep_going(models
  // done, models, local_bytes()) after each; stops early when it returns false. Returns the
  // models done. Safe beside queries, and from several
  // threads at once. A model whose data is damaged is passed over here (a query that uses it
  // gets the error).
  int warm_up(const std::function<bool(int done, int total, std::size_t bytes)>& keep_going = {}) const;
  static constexpr std::size_t kMaxKeptAffinities = 200000;

 private:
  SuggestionLibrary() = default;
  LibraryIndex index_;
  std::vector<SuggestionModel> models_;
  int skipped_ = 0;
  int without_removal_ = 0;
  struct Damage;                  // damaged(): the list and its mutex
  std::unique_ptr<Damage> damage_;
  void note_damaged(DamagedModel d) const;
  struct Lazy;                  // the store handle and the cache of made local signatures
  std::unique_ptr<Lazy> lazy_;  // null: every model's local signatures are in models_
  LocalSignatures make_local(int i) const;  // lazy: model i's from its recipe or stored blob
  struct Removal;                  // removal(): per-model once flags and kept signatures
  std::unique_ptr<Removal> removal_;
  struct Shapes;                  // segment_shapes(): per-model once flags and kept signatures
  std::unique_ptr<Shapes> shapes_;
  struct Affinities;                  // affinity(): kept pairs
  std::unique_ptr<Affinities> affinities_;
};

// Fills num_segments and segment_share from sample_segment.
void finish_segment_stats(SuggestionModel& m);

}  // namespace inspire
