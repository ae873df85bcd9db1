#include "eval/eval_library.h"

#include <tbb/parallel_for.h>

#include <atomic>
#include <map>
#include <optional>

#include "core/error.h"
#include "library/store.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

EvalLibrary analyzed(const std::vector<fs::path>& files, const EvalLibraryOptions& o, const ProgressFn& progress) {
  AnalyzeOptions ao = o.analyze;
  ao.library_stages = true;
  ao.parallel = false;
  std::vector<std::optional<ShapeAnalysis>> analyses(files.size());
  std::atomic<std::size_t> done{0};
  tbb::parallel_for(std::size_t{0}, files.size(), [&](std::size_t i) {
    try {
      ShapeAnalysis a = analyze_file(files[i], ao);
      a.mesh = Mesh();
      analyses[i] = std::move(a);
    } catch (const InputError&) {
    }
    if (progress) progress(++done, files.size());
  });
  EvalLibrary b;
  b.file_model.assign(files.size(), -1);
  std::vector<ModelRecord> records;
  std::vector<Signature> d3, d2;
  std::vector<SuggestionModel> models;
  double secs = 0;
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (!analyses[i]) continue;
    ShapeAnalysis& a = *analyses[i];
    ModelRecord rec;
    rec.id = static_cast<std::int64_t>(records.size()) + 1;
    rec.path = fs::weakly_canonical(files[i]).string();
    rec.class_name = files[i].parent_path().filename().string();
    rec.transform = a.to_unit;
    b.file_model[i] = static_cast<int>(records.size());
    b.files.push_back(rec.path);
    records.push_back(rec);
    d3.push_back(a.d3);
    d2.push_back(a.d2);
    SuggestionModel sm;
    sm.samples = std::move(a.samples);
    sm.local = std::move(a.local);
    sm.face_segment = a.segments.face_segment;
    sm.sample_segment = a.segments.sample_segment;
    if (!a.removal.d3.empty()) sm.removal = std::make_shared<const RemovalSignatures>(std::move(a.removal));
    finish_segment_stats(sm);
    models.push_back(std::move(sm));
    secs += a.seconds;
  }
  b.seconds_per_model = records.empty() ? 0 : secs / static_cast<double>(records.size());
  b.library = std::make_unique<SuggestionLibrary>(LibraryIndex::from_signatures(records, d3, d2), std::move(models));
  return b;
}

EvalLibrary stored(const std::vector<fs::path>& files, const EvalLibraryOptions& o) {
  const LibraryStore store = LibraryStore::open(o.library, OpenMode::kReadOnly);
  EvalLibrary b;
  b.library = std::make_unique<SuggestionLibrary>(SuggestionLibrary::load(store));
  if (auto n = store.meta_get("samples")) b.samples = std::stoi(*n);
  std::map<fs::path, std::size_t> by_path;
  for (std::size_t i = 0; i < files.size(); ++i) by_path[fs::weakly_canonical(files[i])] = i;
  b.file_model.assign(files.size(), -1);
  for (int i = 0; i < b.library->size(); ++i) {
    const fs::path p = fs::weakly_canonical(b.library->index().models()[static_cast<std::size_t>(i)].path);
    const auto it = by_path.find(p);
    if (it == by_path.end())
      throw InputError(o.library.string() + ": model " + p.string() + " is not a mesh of the evaluated folders");
    b.file_model[it->second] = i;
    b.files.push_back(p);
  }
  return b;
}

}  // namespace

EvalLibrary build_eval_library(const std::vector<fs::path>& files, const EvalLibraryOptions& o, const ProgressFn& progress) {
  return o.library.empty() ? analyzed(files, o, progress) : stored(files, o);
}

}  // namespace inspire
