// SuggestionLibrary loaded from a library file: the lazily read local signatures equal the
// eagerly read ones, give the same suggestions, and a damaged blob is an InputError naming
// the model, raised when the blob is first needed.
#include "suggest/suggestion_library.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <thread>
#include <unistd.h>

#include "core/error.h"
#include "library/indexer.h"
#include "library/model_blobs.h"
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

SuggestionLibraryOptions eager() {
  SuggestionLibraryOptions o;
  o.lazy_local = false;
  return o;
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
    EXPECT_TRUE(lazy.model(i).local.empty());  // not read at load time
    ASSERT_EQ(lazy.local(i).size(), lazy.model(i).samples.size());
    EXPECT_EQ(lazy.local(i).to_bytes(), eager.local(i).to_bytes());
    EXPECT_EQ(&lazy.local(i), &lazy.local(i));  // read once, then kept
  }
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

TEST(SuggestionLibrary, DamagedLocalSignaturesNameTheModelWhenFirstRead) {
  const fs::path copy = folder().dir / "damaged.inspire";
  fs::copy_file(folder().dir / "lib.inspire", copy, fs::copy_options::overwrite_existing);
  std::int64_t victim = 0;
  std::string victim_path;
  {
    LibraryStore rw = LibraryStore::open(copy, OpenMode::kReadWrite);
    victim = rw.models().front().id;
    victim_path = rw.models().front().path;
    ASSERT_TRUE(rw.add_blobs(victim, {{kBlobLocal, std::vector<std::uint8_t>{1, 2, 3, 4, 5}}}));
  }
  const LibraryStore store = LibraryStore::open(copy, OpenMode::kReadOnly);
  try {
    (void)SuggestionLibrary::load(store, eager());
    ADD_FAILURE() << "eager load accepted a damaged blob";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(victim_path), std::string::npos) << e.what();
  }
  const SuggestionLibrary lazy = SuggestionLibrary::load(store);  // nothing read yet
  int at = -1;
  for (int i = 0; i < lazy.size(); ++i)
    if (lazy.index().models()[static_cast<std::size_t>(i)].id == victim) at = i;
  ASSERT_GE(at, 0);
  EXPECT_THROW((void)lazy.local(at), InputError);
  EXPECT_THROW((void)lazy.local(at), InputError);  // still an error the second time, not a crash
  for (int i = 0; i < lazy.size(); ++i)
    if (i != at) {
      EXPECT_EQ(lazy.local(i).size(), lazy.model(i).samples.size());
    }
}

TEST(SuggestionLibrary, DerivedSignaturesAreMadeOncePerModelAndKeyedBySettings) {
  const LibraryStore store = LibraryStore::open(folder().dir / "lib.inspire", OpenMode::kReadOnly);
  const SuggestionLibrary lib = SuggestionLibrary::load(store);
  ASSERT_GE(lib.size(), 2);
  std::atomic<int> made{0};
  const SuggestionModel& m0 = lib.model(0);
  auto make = [&] {
    ++made;
    return removal_signatures(m0);
  };
  // Several threads ask for model 0 at once: made once, everyone gets the same signatures.
  std::vector<SuggestionLibrary::DerivedSignatures> got(4);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < got.size(); ++t) threads.emplace_back([&, t] { got[t] = lib.derived_signatures(0, 7, make); });
  for (auto& t : threads) t.join();
  EXPECT_EQ(made.load(), 1);
  const std::vector<Signature> direct = removal_signatures(m0);
  ASSERT_EQ(direct.size(), static_cast<std::size_t>(m0.num_segments) + 1);
  ASSERT_FALSE(direct[0].empty());
  for (const auto& p : got) {
    ASSERT_TRUE(p);
    EXPECT_EQ(p.get(), got[0].get());  // one cached copy, shared
    const std::vector<Signature>& g = *p;
    ASSERT_EQ(g.size(), direct.size());
    for (std::size_t k = 0; k < g.size(); ++k) {
      EXPECT_EQ(g[k].empty(), direct[k].empty());
      if (!g[k].empty()) {
        EXPECT_FLOAT_EQ(signature_similarity(g[k], direct[k]), 1.0f);
      }
    }
  }
  // Another key: made again and not kept; the first key still hits the cache.
  (void)lib.derived_signatures(0, 8, make);
  EXPECT_EQ(made.load(), 2);
  (void)lib.derived_signatures(0, 7, make);
  EXPECT_EQ(made.load(), 2);
  // Another model: its own entry.
  (void)lib.derived_signatures(1, 7, make);
  EXPECT_EQ(made.load(), 3);
}
