// SuggestionLibrary loaded from a library file: the lazily read local signatures equal the
// eagerly read ones, give the same suggestions, and a model with a damaged blob is passed over
// and named, the rest served, until `inspire index` makes it again.
#include "suggest/suggestion_library.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <map>
#include <filesystem>
#include <thread>
#include <unistd.h>

#include "core/error.h"
#include "library/indexer.h"
#include "library/model_blobs.h"
#include "library/removal_d3.h"
#include "library/segment_labels.h"
#include "sampling/sample_blob.h"
#include "suggest/suggest.h"
#include "synth/generator.h"
#include "synth/off_writer.h"

using namespace inspire;
namespace fs = std::filesystem;

namespace {

struct Folder {
  fs::path dir = fs::temp_directory_path() / ("inspire_sugglib_" + std::to_string(::getpid()));
  Folder() {
    fs::remove_all(dir);
    for (const char* cls : {"Airplane", "Chair"})
      for (int k = 0; k < 3; ++k) {
        fs::create_directories(dir / "data" / cls);
        synth::write_off(dir / "data" / cls / (std::to_string(k) + ".off"), generate_model(cls, k, 2010));
      }
    IndexOptions o;
    o.threads = 2;
    const IndexResult r = index_library({dir / "data"}, dir / "lib.inspire", o);
    EXPECT_EQ(r.added, 6);
  }
  ~Folder() { fs::remove_all(dir); }
};

const Folder& folder() {
  static Folder f;
  return f;
}

// A copy of the fixture's library under `name`, to damage or upgrade.
fs::path library_copy(const std::string& name) {
  const fs::path copy = folder().dir / name;
  fs::copy_file(folder().dir / "lib.inspire", copy, fs::copy_options::overwrite_existing);
  return copy;
}

// `inspire index` of the fixture's folder into `library` (2 threads).
IndexResult reindex(const fs::path& library) {
  IndexOptions o;
  o.threads = 2;
  return index_library({folder().dir / "data"}, library, o);
}

SuggestionLibraryOptions eager() {
  SuggestionLibraryOptions o;
  o.lazy_local = false;
  return o;
}

// Turns a library copy into one indexed before local signature recipes: each model's local
// signatures stored whole (LocalSignatures::to_bytes, as it was), no recipe.
void make_older(const fs::path& library) {
  LibraryStore rw = LibraryStore::open(library, OpenMode::kReadWrite);
  for (const ModelRecord& rec : rw.models()) {
    const SampleSet samples = samples_from_bytes(*rw.get_blob(rec.id, kBlobSamples));
    const LocalRecipe recipe = LocalRecipe::from_bytes(*rw.get_blob(rec.id, kBlobLocalRecipe));
    ASSERT_TRUE(rw.add_blobs(rec.id, {{kBlobLocal, recipe.make(samples).to_bytes()}}, {kBlobLocalRecipe}));
  }
}

}  // namespace

TEST(SuggestionLibrary, LazyLocalSignaturesEqualEagerOnes) {
  const LibraryStore store = LibraryStore::open(folder().dir / "lib.inspire", OpenMode::kReadOnly);
  const SuggestionLibrary lazy = SuggestionLibrary::load(store);
  const SuggestionLibrary eager = SuggestionLibrary::load(store, ::eager());
  ASSERT_EQ(lazy.size(), 6);
  ASSERT_EQ(eager.size(), 6);
  EXPECT_EQ(lazy.skipped(), 0);
  for (int i = 0; i < lazy.size(); ++i) {
    EXPECT_TRUE(lazy.model(i).local.empty());  // not made at load time
    ASSERT_EQ(lazy.local(i)->size(), lazy.model(i).samples.size());
    EXPECT_EQ(lazy.local(i)->to_bytes(), eager.local(i)->to_bytes());
    EXPECT_EQ(lazy.local(i).get(), lazy.local(i).get());  // made once, then kept
    // Made from the stored samples: exactly what the analysis computes of them.
    const LocalSignatures direct = compute_local_signatures(lazy.model(i).samples).signatures;
    ASSERT_EQ(direct.size(), lazy.local(i)->size());
    for (int r = 0; r < direct.size(); r += 97)
      EXPECT_TRUE(std::equal(direct.row(r), direct.row(r) + direct.stride(), lazy.local(i)->row(r))) << i << ":" << r;
  }
  // Only a recipe per model is stored, a few hundred bytes.
  for (const ModelRecord& rec : store.models()) {
    EXPECT_FALSE(store.get_blob(rec.id, kBlobLocal)) << rec.path;
    EXPECT_LT(store.get_blob(rec.id, kBlobLocalRecipe)->size(), 1000u) << rec.path;
  }
}

TEST(SuggestionLibrary, TheCacheKeepsItsBudgetAndHandlesOutliveEviction) {
  const LibraryStore store = LibraryStore::open(folder().dir / "lib.inspire", OpenMode::kReadOnly);
  SuggestionLibraryOptions o;
  o.local_cache_mb = 0;  // only the last one made is kept
  const SuggestionLibrary lib = SuggestionLibrary::load(store, o);
  const auto first = lib.local(0);
  const std::vector<std::uint8_t> first_bytes = first->to_bytes();
  EXPECT_EQ(lib.local_bytes(), first->memory_bytes());
  const auto second = lib.local(1);
  EXPECT_EQ(lib.local_bytes(), second->memory_bytes());  // the first was dropped ...
  EXPECT_EQ(first->to_bytes(), first_bytes);             // ... but the handle still holds it
  const auto again = lib.local(0);
  EXPECT_NE(again.get(), first.get());  // made again
  EXPECT_EQ(again->to_bytes(), first_bytes);
  // A budget of two models' rows keeps the two used last.
  o.local_cache_mb = (2 * first->memory_bytes() + (1u << 20) - 1) >> 20;
  const SuggestionLibrary two = SuggestionLibrary::load(store, o);
  const auto a = two.local(0), b = two.local(1);
  EXPECT_EQ(two.local(0).get(), a.get());
  EXPECT_EQ(two.local(1).get(), b.get());
  two.local(2);  // drops model 0, the least recently used
  EXPECT_EQ(two.local(1).get(), b.get());
  EXPECT_NE(two.local(0).get(), a.get());
  EXPECT_LE(two.local_bytes(), o.local_cache_mb << 20);
}

TEST(SuggestionLibrary, LazyLoadingIsSafeFromSeveralThreadsAndGivesTheSameSuggestions) {
  const LibraryStore store = LibraryStore::open(folder().dir / "lib.inspire", OpenMode::kReadOnly);
  const SuggestionLibrary lazy = SuggestionLibrary::load(store);
  const SuggestionLibrary eager = SuggestionLibrary::load(store, ::eager());
  std::vector<std::string> labels;
  const Mesh chair = generate_model("Chair", 7, 2010, &labels);
  AnalyzeOptions ao;
  SuggestOptions so;
  so.threads = 4;  // several models' signatures are read at once
  const SuggestQuery q = prepare_query(analyze_mesh(chair, ao), so);
  const SuggestResult a = suggest(q, lazy, so), b = suggest(q, eager, so);
  ASSERT_EQ(a.suggestions.size(), b.suggestions.size());
  EXPECT_FALSE(a.suggestions.empty());
  for (std::size_t k = 0; k < a.suggestions.size(); ++k) EXPECT_EQ(a.suggestions[k].id, b.suggestions[k].id);
}

// A damaged or truncated recipe: the model is left out at load and named, the rest served, until
// `inspire index` makes it again.
TEST(SuggestionLibrary, ADamagedRecipeLeavesTheModelOutAndNamesIt) {
  for (const bool truncated : {false, true}) {
    const fs::path copy = library_copy("damaged_recipe.inspire");
    std::string victim_path;
    {
      LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
      const ModelRecord rec = rw.models()[1];
      victim_path = rec.path;
      std::vector<std::uint8_t> blob = *rw.get_blob(rec.id, kBlobLocalRecipe);
      if (truncated) {
        blob.resize(blob.size() - 20);
      } else {
        blob[blob.size() / 2] ^= 0x10;
      }
      ASSERT_TRUE(rw.add_blobs(rec.id, {{kBlobLocalRecipe, blob}}));
    }
    for (const bool lazily : {true, false}) {
      const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
      const SuggestionLibrary lib = SuggestionLibrary::load(store, lazily ? SuggestionLibraryOptions{} : eager());
      EXPECT_EQ(lib.size(), 5);
      const auto d = lib.damaged();
      ASSERT_EQ(d.size(), 1u);
      EXPECT_EQ(d[0].path, victim_path);
      EXPECT_NE(d[0].message.find(victim_path), std::string::npos) << d[0].message;
      EXPECT_NE(d[0].message.find("local signature recipe"), std::string::npos) << d[0].message;
      EXPECT_NE(d[0].message.find("inspire index"), std::string::npos) << d[0].message;
      SuggestOptions so;
      so.models = 5;
      const SuggestQuery q = prepare_query(analyze_mesh(generate_model("Chair", 7, 2010), AnalyzeOptions{}), so);
      EXPECT_FALSE(suggest(q, lib, so).suggestions.empty());
    }
    const IndexResult r = reindex(copy);
    EXPECT_EQ(r.failed, 0);
    EXPECT_EQ(r.upgraded, 1);
    const LibraryStore mended = LibraryStore::open(copy, OpenMode::kReadOnly);
    const SuggestionLibrary again = SuggestionLibrary::load(mended);
    EXPECT_EQ(again.size(), 6);
    EXPECT_TRUE(again.damaged().empty());
  }
}

// A library indexed before recipes is served as it is (its stored local signatures read on first
// use); `inspire index` replaces them by recipes without analysing the meshes again (the same
// recipes a fresh index stores) and gives the space back.
TEST(SuggestionLibrary, AnOlderLibraryIsServedAndUpgradedToRecipes) {
  const fs::path copy = library_copy("older.inspire");
  make_older(copy);
  const auto older_size = fs::file_size(copy);
  std::vector<std::string> before;
  {
    const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
    const SuggestionLibrary lib = SuggestionLibrary::load(store);
    ASSERT_EQ(lib.size(), 6);
    for (int i = 0; i < lib.size(); ++i) EXPECT_EQ(lib.local(i)->size(), lib.model(i).samples.size());
    SuggestOptions so;
    const SuggestQuery q = prepare_query(analyze_mesh(generate_model("Chair", 7, 2010), AnalyzeOptions{}), so);
    EXPECT_FALSE(suggest(q, lib, so).suggestions.empty());
  }
  const IndexResult r = reindex(copy);
  EXPECT_EQ(r.upgraded, 6);
  EXPECT_EQ(r.added + r.updated + r.failed, 0);
  EXPECT_GT(r.bytes_reclaimed, 0);
  EXPECT_LT(fs::file_size(copy), older_size / 2);
  const LibraryStore upgraded = LibraryStore::open(copy, OpenMode::kReadOnly);
  const LibraryStore fresh = LibraryStore::open(folder().dir / "lib.inspire", OpenMode::kReadOnly);
  for (const ModelRecord& rec : upgraded.models()) {
    EXPECT_FALSE(upgraded.get_blob(rec.id, kBlobLocal)) << rec.path;
    const auto original = fresh.find_by_path(rec.path);
    ASSERT_TRUE(original);
    EXPECT_EQ(*upgraded.get_blob(rec.id, kBlobLocalRecipe), *fresh.get_blob(original->id, kBlobLocalRecipe)) << rec.path;
  }
  EXPECT_EQ(reindex(copy).unchanged, 6);  // nothing left to do
}

// An older library's damaged stored signatures: passed over with a message naming the model, the
// rest served.
TEST(SuggestionLibrary, DamagedLocalSignaturesPassTheModelOverAndNameIt) {
  const fs::path copy = library_copy("damaged.inspire");
  make_older(copy);
  std::int64_t victim = 0;
  std::string victim_path;
  {
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    victim = rw.models().front().id;
    victim_path = rw.models().front().path;
    ASSERT_TRUE(rw.add_blobs(victim, {{kBlobLocal, std::vector<std::uint8_t>{1, 2, 3, 4, 5}}}));
  }
  const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
  auto names_victim = [&](const std::vector<DamagedModel>& d) {
    return d.size() == 1 && d[0].path == victim_path && d[0].message.find(victim_path) != std::string::npos &&
           d[0].message.find("inspire index") != std::string::npos;  // says how to mend it
  };
  const SuggestionLibrary eagerly = SuggestionLibrary::load(store, eager());  // left out at load
  EXPECT_EQ(eagerly.size(), 5);
  EXPECT_TRUE(names_victim(eagerly.damaged()));
  for (int i = 0; i < eagerly.size(); ++i) EXPECT_NE(eagerly.index().models()[static_cast<std::size_t>(i)].id, victim);

  const SuggestionLibrary lazy = SuggestionLibrary::load(store);  // nothing read yet
  EXPECT_TRUE(lazy.damaged().empty());
  int at = -1;
  for (int i = 0; i < lazy.size(); ++i)
    if (lazy.index().models()[static_cast<std::size_t>(i)].id == victim) at = i;
  ASSERT_GE(at, 0);
  EXPECT_TRUE(lazy.local(at)->empty());
  EXPECT_TRUE(lazy.local(at)->empty());  // the same the second time, and named once
  EXPECT_TRUE(names_victim(lazy.damaged()));
  for (int i = 0; i < lazy.size(); ++i)
    if (i != at) {
      EXPECT_EQ(lazy.local(i)->size(), lazy.model(i).samples.size());
    }
  // A page still comes from the rest of the library, the damaged model among its candidates.
  const SuggestionLibrary warmed = SuggestionLibrary::load(store);
  EXPECT_EQ(warmed.warm_up(), warmed.size());
  EXPECT_TRUE(names_victim(warmed.damaged()));
  SuggestOptions so;
  so.models = 6;
  const SuggestQuery q = prepare_query(analyze_mesh(generate_model("Chair", 7, 2010), AnalyzeOptions{}), so);
  EXPECT_FALSE(suggest(q, warmed, so).suggestions.empty());

  // `inspire index` makes the model again without --force.
  const IndexResult r = reindex(copy);
  EXPECT_EQ(r.failed, 0);
  EXPECT_EQ(r.upgraded, 6);  // the damaged one made again from its mesh, the others given recipes
  const LibraryStore mended = LibraryStore::open(copy, OpenMode::kReadOnly);
  const SuggestionLibrary again = SuggestionLibrary::load(mended, eager());
  EXPECT_EQ(again.size(), 6);
  EXPECT_TRUE(again.damaged().empty());
}

// Damaged samples or signatures leave the model out at load, and the index repairs it.
TEST(SuggestionLibrary, DamagedSamplesOrSignaturesLeaveTheModelOutUntilReindexed) {
  for (const char* kind : {kBlobSamples, kBlobD3, kBlobSegments}) {
    const fs::path copy = library_copy(std::string("damaged_") + kind + ".inspire");
    std::string victim_path;
    {
      LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
      victim_path = rw.models().back().path;
      ASSERT_TRUE(rw.add_blobs(rw.models().back().id, {{kind, std::vector<std::uint8_t>{9, 9, 9}}}));
    }
    {
      const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
      const SuggestionLibrary lib = SuggestionLibrary::load(store);
      EXPECT_EQ(lib.size(), 5) << kind;
      const auto d = lib.damaged();
      ASSERT_EQ(d.size(), 1u) << kind;
      EXPECT_EQ(d[0].path, victim_path);
      EXPECT_NE(d[0].message.find(victim_path), std::string::npos) << d[0].message;
    }
    const IndexResult r = reindex(copy);
    EXPECT_EQ(r.failed, 0) << kind;
    EXPECT_EQ(r.repaired + r.upgraded, 1) << kind;
    const LibraryStore mended = LibraryStore::open(copy, OpenMode::kReadOnly);
    EXPECT_EQ(SuggestionLibrary::load(mended).size(), 6) << kind;
  }
}

TEST(SuggestionLibrary, WarmUpReadsEveryModelInOrderAndStopsWhenTold) {
  const LibraryStore store = LibraryStore::open(folder().dir / "lib.inspire", OpenMode::kReadOnly);
  const SuggestionLibrary lazy = SuggestionLibrary::load(store);
  std::vector<int> seen;
  std::size_t last = 0;
  EXPECT_EQ(lazy.warm_up([&](int done, int total, std::size_t bytes) {
    EXPECT_EQ(total, lazy.size());
    EXPECT_GT(bytes, last);  // every model adds its signatures (the cache has room for all six)
    last = bytes;
    seen.push_back(done);
    return true;
  }), lazy.size());
  ASSERT_EQ(seen.size(), static_cast<std::size_t>(lazy.size()));
  for (std::size_t k = 0; k < seen.size(); ++k) EXPECT_EQ(seen[k], static_cast<int>(k) + 1);
  // What it read is what a query reads.
  const SuggestionLibrary eager = SuggestionLibrary::load(store, ::eager());
  for (int i = 0; i < lazy.size(); ++i) {
    EXPECT_EQ(lazy.local(i)->to_bytes(), eager.local(i)->to_bytes());
    EXPECT_EQ(lazy.segment_shapes(i).size(), static_cast<std::size_t>(lazy.model(i).num_segments));
  }
  // Told to stop after the first model, it stops there.
  const SuggestionLibrary other = SuggestionLibrary::load(store);
  EXPECT_EQ(other.warm_up([](int, int, std::size_t) { return false; }), 1);
  EXPECT_EQ(eager.warm_up(), eager.size());  // nothing to read: the eager library has it all
}

namespace {

void expect_same_signatures(const RemovalSignatures& a, const RemovalSignatures& b) {
  ASSERT_EQ(a.d3.size(), b.d3.size());
  for (std::size_t k = 0; k < a.d3.size(); ++k) {
    EXPECT_EQ(a.d3[k].empty(), b.d3[k].empty()) << k;
    if (!a.d3[k].empty() && !b.d3[k].empty()) {
      EXPECT_FLOAT_EQ(signature_similarity(a.d3[k], b.d3[k]), 1.0f) << k;
    }
  }
}

}  // namespace

TEST(SuggestionLibrary, RemovalSignaturesAreStoredByTheIndexerAndReadAtLoad) {
  const fs::path copy = library_copy("removal.inspire");
  RemovalOptions other;
  other.stride = 3;
  std::int64_t victim = 0;
  {
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    for (const ModelRecord& rec : rw.models()) {
      const auto kinds = rw.blob_kinds(rec.id);
      EXPECT_EQ(std::count(kinds.begin(), kinds.end(), std::string(kBlobRemoval)), 1) << rec.path;
    }
    // Model 0's stored signatures replaced by ones made with other options: load must use them.
    victim = rw.models().front().id;
    const auto samples = samples_from_bytes(*rw.get_blob(victim, kBlobSamples));
    const auto segs = segment_labels_from_bytes(*rw.get_blob(victim, kBlobSegments));
    ASSERT_TRUE(rw.add_blobs(victim, {{kBlobRemoval, removal_signatures(samples, segs.sample_segment, other).to_bytes()}}));
  }
  const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
  const SuggestionLibrary lib = SuggestionLibrary::load(store);
  ASSERT_EQ(lib.size(), 6);
  EXPECT_EQ(lib.without_removal(), 0);
  int at = -1;
  for (int i = 0; i < lib.size(); ++i)
    if (lib.index().models()[static_cast<std::size_t>(i)].id == victim) at = i;
  ASSERT_GE(at, 0);
  for (int i = 0; i < lib.size(); ++i) {
    const SuggestionModel& m = lib.model(i);
    const RemovalSignatures direct = removal_signatures(m.samples, m.sample_segment, i == at ? other : RemovalOptions{});
    ASSERT_EQ(direct.d3.size(), static_cast<std::size_t>(m.num_segments) + 1);
    ASSERT_FALSE(direct.d3[0].empty());
    const auto kept = lib.removal(i, direct.options);
    ASSERT_TRUE(kept);
    EXPECT_EQ(kept.get(), lib.removal(i, direct.options).get()) << "kept, not made again";
    expect_same_signatures(*kept, direct);
  }
  // Model `at` holds the stored stride-3 signatures: the default options are made afresh each time.
  const auto fresh1 = lib.removal(at, RemovalOptions{}), fresh2 = lib.removal(at, RemovalOptions{});
  EXPECT_EQ(fresh1->options.stride, RemovalOptions{}.stride);
  EXPECT_NE(fresh1.get(), fresh2.get());
}

TEST(SuggestionLibrary, RemovalSignaturesAreMadeOnceWhenTheLibraryLacksThem) {
  const fs::path copy = library_copy("no_removal.inspire");
  {
    // A library indexed before removal signatures existed.
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    EXPECT_EQ(rw.remove_blob_kind(kBlobRemoval), 6);
  }
  const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
  const SuggestionLibrary lib = SuggestionLibrary::load(store);
  ASSERT_GE(lib.size(), 2);
  EXPECT_EQ(lib.without_removal(), lib.size());
  // Several threads ask for model 0 at once: made once, everyone gets the same handle.
  std::vector<std::shared_ptr<const RemovalSignatures>> got(4);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < got.size(); ++t) threads.emplace_back([&, t] { got[t] = lib.removal(0, RemovalOptions{}); });
  for (auto& t : threads) t.join();
  const SuggestionModel& m0 = lib.model(0);
  const RemovalSignatures direct = removal_signatures(m0.samples, m0.sample_segment);
  for (const auto& g : got) {
    ASSERT_TRUE(g);
    EXPECT_EQ(g.get(), got[0].get());
    expect_same_signatures(*g, direct);
  }
  // Other options: made again and not kept; the first options stay kept.
  RemovalOptions other;
  other.stride = 3;
  EXPECT_NE(lib.removal(0, other).get(), lib.removal(0, other).get());
  EXPECT_EQ(lib.removal(0, other)->options.stride, 3);
  EXPECT_EQ(lib.removal(0, RemovalOptions{}).get(), got[0].get());
}

TEST(SuggestionLibrary, IndexingALibraryWithoutRemovalSignaturesAddsThemFromStoredData) {
  const fs::path copy = library_copy("upgrade_removal.inspire");
  std::map<std::int64_t, std::vector<std::uint8_t>> local_before;
  {
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    EXPECT_EQ(rw.remove_blob_kind(kBlobRemoval), 6);
    for (const ModelRecord& rec : rw.models()) local_before[rec.id] = *rw.get_blob(rec.id, kBlobLocalRecipe);
  }
  const IndexResult r = reindex(copy);
  EXPECT_EQ(r.upgraded, 6);
  EXPECT_EQ(r.added + r.updated + r.failed, 0);
  const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
  for (const ModelRecord& rec : store.models()) {
    const auto blob = store.get_blob(rec.id, kBlobRemoval);
    ASSERT_TRUE(blob) << rec.path;
    const RemovalSignatures got = RemovalSignatures::from_bytes(*blob);
    const auto samples = samples_from_bytes(*store.get_blob(rec.id, kBlobSamples));
    const auto segs = segment_labels_from_bytes(*store.get_blob(rec.id, kBlobSegments));
    expect_same_signatures(got, removal_signatures(samples, segs.sample_segment));
    EXPECT_EQ(*store.get_blob(rec.id, kBlobLocalRecipe), local_before[rec.id]) << "local signatures were not recomputed";
  }
  // A second run finds nothing to do.
  EXPECT_EQ(reindex(copy).unchanged, 6);
}

TEST(SuggestionLibrary, DamagedRemovalSignaturesAreMadeAgainOnFirstUse) {
  const fs::path copy = library_copy("damaged_removal.inspire");
  {
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    const ModelRecord rec = rw.models().back();
    std::vector<std::uint8_t> blob = *rw.get_blob(rec.id, kBlobRemoval);
    blob.resize(blob.size() / 2);  // truncated
    ASSERT_TRUE(rw.add_blobs(rec.id, {{kBlobRemoval, blob}}));
  }
  {
    // Derived data: the model is served, its removal signatures made from its samples.
    const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
    const SuggestionLibrary lib = SuggestionLibrary::load(store);
    EXPECT_EQ(lib.size(), 6);
    EXPECT_EQ(lib.without_removal(), 1);
    EXPECT_TRUE(lib.damaged().empty());
  }
  // Indexing the library again makes that model's signatures anew (no --force needed), and
  // the library loads.
  const IndexResult r = reindex(copy);
  EXPECT_EQ(r.upgraded, 1);
  EXPECT_EQ(r.unchanged, 5);
  const LibraryStore repaired = LibraryStore::open(copy, OpenMode::kReadOnly);
  const SuggestionLibrary lib = SuggestionLibrary::load(repaired);
  EXPECT_EQ(lib.without_removal(), 0);
}

TEST(SuggestionLibrary, IndexingRemakesRemovalSignaturesOfOtherOptions) {
  // A model whose stored removal signatures were made with other options (an older default)
  // gets them made again with the current ones; the others are left alone.
  const fs::path copy = library_copy("other_removal.inspire");
  std::int64_t victim = 0;
  std::vector<std::uint8_t> untouched_before;
  {
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    victim = rw.models().front().id;
    const auto samples = samples_from_bytes(*rw.get_blob(victim, kBlobSamples));
    const auto segs = segment_labels_from_bytes(*rw.get_blob(victim, kBlobSegments));
    RemovalOptions other;
    other.stride = 3;
    ASSERT_TRUE(rw.add_blobs(victim, {{kBlobRemoval, removal_signatures(samples, segs.sample_segment, other).to_bytes()}}));
    untouched_before = *rw.get_blob(rw.models().back().id, kBlobRemoval);
  }
  const IndexResult r = reindex(copy);
  EXPECT_EQ(r.upgraded, 1);
  EXPECT_EQ(r.unchanged, 5);
  const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
  EXPECT_EQ(RemovalSignatures::from_bytes(*store.get_blob(victim, kBlobRemoval)).options, RemovalOptions{});
  EXPECT_EQ(*store.get_blob(store.models().back().id, kBlobRemoval), untouched_before);
  EXPECT_EQ(reindex(copy).unchanged, 6);
}

TEST(SuggestionLibrary, IndexingRemakesRemovalSignaturesOfAnotherSegmentation) {
  // A removal blob with the current options but made for another segmentation (one entry per
  // segment of that one) is stale: the library loads without it (made on first use), and
  // indexing makes it again for the stored segments.
  const fs::path copy = library_copy("stale_removal.inspire");
  std::int64_t victim = 0;
  std::vector<int> stored_segments;
  {
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    victim = rw.models().front().id;
    const auto samples = samples_from_bytes(*rw.get_blob(victim, kBlobSamples));
    stored_segments = segment_labels_from_bytes(*rw.get_blob(victim, kBlobSegments)).sample_segment;
    const std::vector<int> one_segment(stored_segments.size(), 0);
    const RemovalSignatures stale = removal_signatures(samples, one_segment);
    ASSERT_FALSE(stale.fits(stored_segments));
    ASSERT_TRUE(rw.add_blobs(victim, {{kBlobRemoval, stale.to_bytes()}}));
  }
  {
    const SuggestionLibrary lib = SuggestionLibrary::load(LibraryStore::open(copy, OpenMode::kReadOnly));
    EXPECT_EQ(lib.without_removal(), 1);
  }
  const IndexResult r = reindex(copy);
  EXPECT_EQ(r.upgraded, 1);
  EXPECT_EQ(r.unchanged, 5);
  const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
  EXPECT_TRUE(RemovalSignatures::from_bytes(*store.get_blob(victim, kBlobRemoval)).fits(stored_segments));
  EXPECT_EQ(SuggestionLibrary::load(store).without_removal(), 0);
  EXPECT_EQ(reindex(copy).unchanged, 6);
}

TEST(SuggestionLibrary, IndexingRepairsAModelWhoseSegmentsAreDamaged) {
  // Damaged stored segments: the library loads without the model (naming it); indexing runs that
  // model's library stages again (segments, local and removal signatures, counted as upgraded),
  // leaves the others alone, and the library then loads.
  const fs::path copy = library_copy("damaged_segments.inspire");
  std::string victim_path;
  std::int64_t victim = 0;
  std::vector<std::uint8_t> damaged, other_before;
  {
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    const ModelRecord rec = rw.models().front();
    victim = rec.id;
    victim_path = rec.path;
    damaged = *rw.get_blob(rec.id, kBlobSegments);
    damaged[damaged.size() / 2] ^= 0x5a;  // the checksum no longer matches
    ASSERT_TRUE(rw.add_blobs(rec.id, {{kBlobSegments, damaged}}));
    other_before = *rw.get_blob(rw.models().back().id, kBlobSegments);
  }
  {
    const SuggestionLibrary lib = SuggestionLibrary::load(LibraryStore::open(copy, OpenMode::kReadOnly));
    EXPECT_EQ(lib.size(), 5);
    ASSERT_EQ(lib.damaged().size(), 1u);
    EXPECT_NE(lib.damaged()[0].message.find(victim_path), std::string::npos) << lib.damaged()[0].message;
  }
  const IndexResult r = reindex(copy);
  EXPECT_EQ(r.failed, 0);
  EXPECT_EQ(r.upgraded, 1);
  EXPECT_EQ(r.unchanged, 5);
  const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
  const auto repaired = *store.get_blob(victim, kBlobSegments);
  EXPECT_NE(repaired, damaged);
  const SegmentLabels labels = segment_labels_from_bytes(repaired);
  EXPECT_TRUE(RemovalSignatures::from_bytes(*store.get_blob(victim, kBlobRemoval)).fits(labels.sample_segment));
  EXPECT_EQ(*store.get_blob(store.models().back().id, kBlobSegments), other_before);
  const SuggestionLibrary lib = SuggestionLibrary::load(store);
  EXPECT_EQ(lib.without_removal(), 0);
  EXPECT_EQ(reindex(copy).unchanged, 6);
}
