#include "suggest/suggestion_library.h"

#include <algorithm>
#include <bit>
#include <list>
#include <mutex>
#include <optional>
#include <unordered_map>
#include <unordered_set>

#include "core/error.h"
#include "library/model_blobs.h"
#include "library/segment_labels.h"
#include "sampling/sample_blob.h"
#include "suggest/segment_signature.h"

namespace inspire {

// The cache of lazily made local signatures: least recently used first out past the budget.
struct SuggestionLibrary::Lazy {
  explicit Lazy(LibraryStore s) : store(std::move(s)) {}
  LibraryStore store;                      // own read-only handle (thread-safe)
  std::size_t budget = 0;                  // bytes of rows kept
  std::unique_ptr<std::mutex[]> making;    // per model: held while one thread makes its signatures
  std::mutex mu;                           // guards what follows
  std::list<int> recent;                   // kept models, most recently used first
  struct Entry {
    std::shared_ptr<const LocalSignatures> local;
    std::list<int>::iterator at;           // its place in `recent`
  };
  std::unordered_map<int, Entry> kept;
  std::size_t bytes = 0;                   // rows of the kept signatures

  std::shared_ptr<const LocalSignatures> find(int i) {
    std::lock_guard lock(mu);
    const auto it = kept.find(i);
    if (it == kept.end()) return nullptr;
    recent.splice(recent.begin(), recent, it->second.at);
    return it->second.local;
  }
  void keep(int i, std::shared_ptr<const LocalSignatures> local) {
    std::lock_guard lock(mu);
    bytes += local->memory_bytes();
    recent.push_front(i);
    kept[i] = {std::move(local), recent.begin()};
    while (bytes > budget && recent.size() > 1) {
      const auto last = kept.find(recent.back());
      bytes -= last->second.local->memory_bytes();
      kept.erase(last);
      recent.pop_back();
    }
  }
  // Whether one more model of the mean size kept so far fits without dropping another.
  bool room() {
    std::lock_guard lock(mu);
    return kept.empty() || bytes + bytes / kept.size() <= budget;
  }
};

struct SuggestionLibrary::Damage {
  mutable std::mutex mu;
  std::vector<DamagedModel> list;
};

struct SuggestionLibrary::Removal {
  std::unique_ptr<std::once_flag[]> once;                        // per model
  std::vector<std::shared_ptr<const RemovalSignatures>> kept;    // per model: read at load, or set once under once[i]
};

struct SuggestionLibrary::Shapes {
  std::unique_ptr<std::once_flag[]> once;  // per model
  std::vector<std::vector<Signature>> kept;  // per model, set once under once[i]
};

namespace {

// What a kept affinity was made for (SuggestionLibrary::affinity's arguments).
struct PairKey {
  int a = 0, b = 0, stride = 1;
  float shape_power = 0;
  bool operator==(const PairKey&) const = default;
};

struct PairKeyHash {
  std::size_t operator()(const PairKey& k) const {
    const std::uint64_t models = (static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.a)) << 32) | static_cast<std::uint32_t>(k.b);
    const std::uint64_t variant = (static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.stride)) << 32) | std::bit_cast<std::uint32_t>(k.shape_power);
    return std::hash<std::uint64_t>{}(models) ^ (std::hash<std::uint64_t>{}(variant) * 0x9e3779b97f4a7c15ull);
  }
};

}  // namespace

struct SuggestionLibrary::Affinities {
  std::mutex mutex;  // guards the map
  std::unordered_map<PairKey, std::shared_ptr<const SegmentAffinity>, PairKeyHash> kept;  // affinity()'s arguments -> affinity
};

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
  const auto n = models_.size();
  removal_ = std::make_unique<Removal>(
      Removal{std::make_unique<std::once_flag[]>(n), std::vector<std::shared_ptr<const RemovalSignatures>>(n)});
  for (std::size_t k = 0; k < n; ++k) {
    removal_->kept[k] = std::move(models_[k].removal);  // the model's field is null from here on
    without_removal_ += removal_->kept[k] == nullptr;
  }
  affinities_ = std::make_unique<Affinities>();
  damage_ = std::make_unique<Damage>();
  shapes_ = std::make_unique<Shapes>(Shapes{std::make_unique<std::once_flag[]>(n), std::vector<std::vector<Signature>>(n)});
}

const std::vector<Signature>& SuggestionLibrary::segment_shapes(int i) const {
  const auto k = static_cast<std::size_t>(i);
  std::call_once(shapes_->once[k], [&] {
    const SuggestionModel& m = models_[k];
    shapes_->kept[k] = segment_signatures(m.samples, m.sample_segment, m.num_segments);
  });
  return shapes_->kept[k];
}

std::shared_ptr<const SegmentAffinity> SuggestionLibrary::affinity(int a, int b, int stride, float shape_power) const {
  stride = std::max(1, stride);
  if (!(shape_power > 0)) shape_power = 0;
  const PairKey pair{a, b, stride, shape_power};
  {
    std::lock_guard lock(affinities_->mutex);
    if (auto it = affinities_->kept.find(pair); it != affinities_->kept.end()) return it->second;
  }
  // The subsampled signatures of a model (250 rows of 3.5 KB each at stride 12), copied from its
  // local signatures for this pair only (kept per model they would grow with every model any
  // query's consensus ever met: about 0.9 MB each).
  auto subsample = [&](int i) -> std::shared_ptr<const ConsensusSamples> {
    const SuggestionModel& m = models_[static_cast<std::size_t>(i)];
    const auto l = local(i);
    if (m.num_segments == 0 || l->empty() || l->size() != static_cast<int>(m.sample_segment.size())) return nullptr;
    return std::make_shared<const ConsensusSamples>(consensus_samples(*l, m.sample_segment, m.num_segments, stride));
  };
  const auto sa = subsample(a), sb = subsample(b);
  if (!sa || !sb || !sa->local.compatible(sb->local)) return nullptr;
  // Both directions come from one pass; the other is kept for when it is asked for.
  SegmentAffinityPair both = segment_affinities(*sa, *sb);
  if (shape_power > 0) {
    const std::vector<Signature>&shapes_a = segment_shapes(a), &shapes_b = segment_shapes(b);
    both.ab = shape_weighted(both.ab, shapes_a, shapes_b, shape_power);
    both.ba = shape_weighted(both.ba, shapes_b, shapes_a, shape_power);
  }
  auto made = std::make_shared<const SegmentAffinity>(std::move(both.ab));
  auto back = std::make_shared<const SegmentAffinity>(std::move(both.ba));
  std::lock_guard lock(affinities_->mutex);
  if (affinities_->kept.size() + 2 > kMaxKeptAffinities) return made;
  affinities_->kept.emplace(PairKey{b, a, stride, shape_power}, std::move(back));
  return affinities_->kept.emplace(pair, std::move(made)).first->second;
}

std::shared_ptr<const RemovalSignatures> SuggestionLibrary::removal(int i, const RemovalOptions& options) const {
  const auto k = static_cast<std::size_t>(i);
  const SuggestionModel& m = models_[k];
  auto make = [&] { return std::make_shared<const RemovalSignatures>(removal_signatures(m.samples, m.sample_segment, options)); };
  auto& kept = removal_->kept[k];
  std::call_once(removal_->once[k], [&] {
    if (!kept) kept = make();
  });
  return kept->options == options ? kept : make();
}

SuggestionLibrary::SuggestionLibrary(SuggestionLibrary&&) noexcept = default;
SuggestionLibrary& SuggestionLibrary::operator=(SuggestionLibrary&&) noexcept = default;
SuggestionLibrary::~SuggestionLibrary() = default;

namespace {

std::string damage_message(const LibraryStore& store, const ModelRecord& rec, const std::string& what,
                           const std::string& why) {
  return store.path().string() + ": model " + rec.path + ": damaged " + what + " (" + why +
         "); passed over (`inspire index` on the library makes it again)";
}

}  // namespace

std::vector<DamagedModel> SuggestionLibrary::damaged() const {
  std::lock_guard lock(damage_->mu);
  return damage_->list;
}

void SuggestionLibrary::note_damaged(DamagedModel d) const {
  std::lock_guard lock(damage_->mu);
  for (const DamagedModel& e : damage_->list)
    if (e.path == d.path && e.message == d.message) return;
  damage_->list.push_back(std::move(d));
}

LocalSignatures SuggestionLibrary::make_local(int i) const {
  const auto k = static_cast<std::size_t>(i);
  const SuggestionModel& m = models_[k];
  const ModelRecord& rec = index_.models()[k];
  try {
    if (!m.local_recipe.empty()) return m.local_recipe.make(m.samples);  // one thread: models run in parallel
    if (const auto blob = lazy_->store.get_blob(rec.id, kBlobLocal)) {
      LocalSignatures l = LocalSignatures::from_bytes(*blob);
      if (l.size() == m.samples.size()) return l;  // else re-indexed since load
    }
  } catch (const InputError& e) {
    note_damaged({rec.path, damage_message(lazy_->store, rec, "local signatures", e.what())});
  }
  return {};
}

std::shared_ptr<const LocalSignatures> SuggestionLibrary::local(int i) const {
  const auto k = static_cast<std::size_t>(i);
  if (!lazy_) return {std::shared_ptr<const void>(), &models_[k].local};  // not owning: the library keeps them
  if (auto kept = lazy_->find(i)) return kept;
  std::lock_guard making(lazy_->making[k]);
  if (auto kept = lazy_->find(i)) return kept;  // made by another thread meanwhile
  auto made = std::make_shared<const LocalSignatures>(make_local(i));
  lazy_->keep(i, made);
  return made;
}

std::size_t SuggestionLibrary::local_bytes() const {
  if (lazy_) {
    std::lock_guard lock(lazy_->mu);
    return lazy_->bytes;
  }
  std::size_t bytes = 0;
  for (const SuggestionModel& m : models_) bytes += m.local.memory_bytes();
  return bytes;
}

int SuggestionLibrary::warm_up(const std::function<bool(int, int, std::size_t)>& keep_going) const {
  for (int i = 0; i < size(); ++i) {
    if (lazy_ && !lazy_->room()) return i;  // the cache is full: more would only drop others
    try {
      local(i);
      segment_shapes(i);
    } catch (const std::exception&) {
      // Defensive: local() and segment_shapes() pass damaged data over themselves.
    }
    if (keep_going && !keep_going(i + 1, size(), local_bytes())) return i + 1;
  }
  return size();
}

SuggestionLibrary SuggestionLibrary::load(const LibraryStore& store, const SuggestionLibraryOptions& options) {
  // Models missing any of the three blobs are left out of the index (built once, with its
  // re-ranking graph, over the usable models only); so are those whose samples or segments
  // (read here, once) or eagerly read local signatures fail their check.
  std::unordered_set<std::int64_t> unusable;
  for (const char* kind : {kBlobSamples, kBlobSegments})
    for (std::int64_t id : store.models_without(kind)) unusable.insert(id);
  {
    const std::vector<std::int64_t> no_recipe = store.models_without(kBlobLocalRecipe);
    const std::unordered_set<std::int64_t> without(no_recipe.begin(), no_recipe.end());
    for (std::int64_t id : store.models_without(kBlobLocal))
      if (without.count(id)) unusable.insert(id);  // neither a recipe nor stored signatures
  }
  int skipped = 0;
  std::vector<DamagedModel> damaged;
  std::unordered_map<std::int64_t, SuggestionModel> read;
  LibraryIndex index = LibraryIndex::load(store, [&](const ModelRecord& rec) {
    if (unusable.count(rec.id)) {
      ++skipped;
      return false;
    }
    const auto samples = store.get_blob(rec.id, kBlobSamples);
    const auto segs = store.get_blob(rec.id, kBlobSegments);
    const auto recipe = store.get_blob(rec.id, kBlobLocalRecipe);
    const auto local = options.lazy_local || recipe ? std::optional<std::vector<std::uint8_t>>{} : store.get_blob(rec.id, kBlobLocal);
    if (!samples || !segs || (!options.lazy_local && !recipe && !local)) {
      ++skipped;  // removed by another process since the listing
      return false;
    }
    SuggestionModel m;
    try {
      m.samples = samples_from_bytes(*samples);
      const SegmentLabels labels = segment_labels_from_bytes(*segs);
      m.face_segment = labels.face_segment;
      m.sample_segment = labels.sample_segment;
      if (recipe) {
        m.local_recipe = LocalRecipe::from_bytes(*recipe);
        if (m.local_recipe.size() != m.samples.size())
          throw InputError("local signature recipe made for " + std::to_string(m.local_recipe.size()) + " samples, the model has " +
                           std::to_string(m.samples.size()));
        if (!options.lazy_local) m.local = m.local_recipe.make(m.samples, 0);
      }
      if (local) m.local = LocalSignatures::from_bytes(*local);
    } catch (const InputError& e) {
      damaged.push_back({rec.path, damage_message(store, rec, "samples, segments or local signatures", e.what())});
      return false;
    }
    finish_segment_stats(m);
    if (const auto blob = store.get_blob(rec.id, kBlobRemoval)) {
      try {
        RemovalSignatures r = RemovalSignatures::from_bytes(*blob);
        if (r.fits(m.sample_segment))  // else stale (`inspire index` remakes it): made again on first use
          m.removal = std::make_shared<const RemovalSignatures>(std::move(r));
      } catch (const InputError&) {
        // Made again from the samples on first use; `inspire index` stores them anew.
      }
    }
    read.emplace(rec.id, std::move(m));
    return true;
  });
  std::vector<SuggestionModel> models;
  models.reserve(static_cast<std::size_t>(index.size()));
  for (const ModelRecord& rec : index.models()) models.push_back(std::move(read.at(rec.id)));
  SuggestionLibrary lib(std::move(index), std::move(models));
  lib.skipped_ = skipped;
  for (const DamagedModel& d : lib.index_.damaged()) lib.note_damaged(d);
  for (DamagedModel& d : damaged) lib.note_damaged(std::move(d));
  if (options.lazy_local) {
    lib.lazy_ = std::make_unique<Lazy>(LibraryStore::open(store.path(), OpenMode::kReadOnly));
    lib.lazy_->budget = options.local_cache_mb << 20;
    lib.lazy_->making = std::make_unique<std::mutex[]>(static_cast<std::size_t>(lib.size()));
  }
  return lib;
}

}  // namespace inspire
