#include "library/merge.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <optional>
#include <system_error>

#include "core/error.h"
#include "library/store.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

// The path a file is known by for "is it given twice / is it the output" (symlinks resolved
// where they exist).
fs::path identity(const fs::path& p) {
  std::error_code ec;
  fs::path c = fs::weakly_canonical(p, ec);
  return ec ? fs::absolute(p).lexically_normal() : c;
}

bool exists_nonempty(const fs::path& p) {
  std::error_code ec;
  return fs::exists(p, ec) && fs::file_size(p, ec) > 0 && !ec;
}

// A library's -wal file left beside it would be applied to the file renamed over it: open it
// for writing once (closing the last connection checkpoints and removes the -wal), and refuse
// when it stays (another process has the library open).
void settle_wal(const fs::path& output) {
  const fs::path wal = output.string() + "-wal";
  if (!exists_nonempty(wal)) return;
  { LibraryStore s = LibraryStore::open(output, OpenMode::kReadWrite); }
  if (exists_nonempty(wal))
    throw InputError("cannot replace library " + quoted(output) + ": another process has it open (" + quoted(wal) +
                     " is in use); stop it and merge again");
}

void remove_with_companions(const fs::path& p) {
  std::error_code ec;
  for (const char* suffix : {"", "-journal", "-wal", "-shm"}) fs::remove(p.string() + suffix, ec);
}

struct Copy {
  std::size_t input = 0;  // index into the inputs
  ModelRecord record;
};

}  // namespace

MergeResult merge_libraries(const std::vector<fs::path>& inputs, const fs::path& output, const MergeOptions& options,
                            const ProgressFn& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  if (inputs.empty()) throw InputError("library merge: no input libraries given");
  if (output.empty()) throw InputError("library merge: no output library given");
  std::error_code ec;
  const fs::path out_id = identity(output);
  bool output_is_input = false;
  std::vector<fs::path> ids;
  for (const fs::path& in : inputs) {
    const fs::path id = identity(in);
    if (std::find(ids.begin(), ids.end(), id) != ids.end())
      throw InputError("library merge: " + quoted(in) + " is given twice");
    ids.push_back(id);
    output_is_input = output_is_input || id == out_id;
  }
  if (fs::is_directory(output, ec)) throw InputError("library merge: output " + quoted(output) + " is a directory");
  const bool output_exists = fs::exists(output, ec);
  if (output_exists && !output_is_input && !options.replace)
    throw InputError("library merge: output " + quoted(output) +
                     " exists and is not one of the inputs; pass --replace to overwrite it, or list it as an input");
  fs::path dir = output.parent_path();
  if (dir.empty()) dir = ".";
  if (!fs::is_directory(dir, ec))
    throw InputError("library merge: cannot write " + quoted(output) + ": directory " + quoted(dir) + " does not exist");
  if (output_exists) {
    { const LibraryStore check = LibraryStore::open(output, OpenMode::kReadOnly); }  // only a library is replaced
    settle_wal(output);
  }

  MergeResult result;
  result.inputs = static_cast<int>(inputs.size());
  std::vector<LibraryStore> stores;
  stores.reserve(inputs.size());
  for (const fs::path& in : inputs) stores.push_back(LibraryStore::open(in, OpenMode::kReadOnly));

  // The same analysis settings everywhere (an input without models may have none recorded).
  std::optional<std::string> analysis;
  std::size_t analysis_from = 0;
  std::map<std::string, std::pair<std::string, std::size_t>> meta;  // key -> (value, input)
  for (std::size_t i = 0; i < stores.size(); ++i) {
    const auto m = stores[i].meta_all();
    const auto it = m.find("analysis");
    if (it == m.end()) {
      if (stores[i].model_count() > 0)
        throw InputError("library merge: " + quoted(inputs[i]) +
                         " has models but no recorded analysis settings (meta 'analysis'); index it with `inspire index` first");
    } else if (!analysis) {
      analysis = it->second;
      analysis_from = i;
    } else if (*analysis != it->second) {
      throw InputError("library merge: " + quoted(inputs[analysis_from]) + " and " + quoted(inputs[i]) +
                       " were indexed with different analysis settings ('" + *analysis + "' vs '" + it->second +
                       "'); index them with the same options to merge them");
    }
    for (const auto& [key, value] : m) {
      const auto [at, inserted] = meta.emplace(key, std::make_pair(value, i));
      if (!inserted && at->second.first != value && key != "analysis")
        result.notes.push_back("setting '" + key + "' differs: kept " + quoted(inputs[at->second.second]) + "'s '" +
                               at->second.first + "' over " + quoted(inputs[i]) + "'s '" + value + "'");
    }
  }

  // One copy per path: the newer indexed_at, on a tie the earlier input.
  std::map<std::string, Copy> chosen;
  for (std::size_t i = 0; i < stores.size(); ++i)
    for (ModelRecord& r : stores[i].models()) {
      const auto it = chosen.find(r.path);
      if (it == chosen.end()) {
        std::string path = r.path;
        chosen.emplace(std::move(path), Copy{i, std::move(r)});
        continue;
      }
      Copy& old = it->second;
      const bool newer = r.indexed_at > old.record.indexed_at;
      MergeConflict c;
      c.path = r.path;
      c.same_content = r.hash == old.record.hash;
      c.kept_from = inputs[newer ? i : old.input].string();
      c.dropped_from = inputs[newer ? old.input : i].string();
      c.kept_indexed_at = newer ? r.indexed_at : old.record.indexed_at;
      c.dropped_indexed_at = newer ? old.record.indexed_at : r.indexed_at;
      result.conflicts.push_back(std::move(c));
      if (newer) old = Copy{i, std::move(r)};
    }
  // Failures: the newest per path, kept when newer than the model kept for that path.
  std::map<std::string, FailureRecord> failures;
  for (const LibraryStore& s : stores)
    for (FailureRecord& f : s.failures()) {
      const auto it = failures.find(f.path);
      if (it == failures.end() || f.failed_at > it->second.failed_at) failures[f.path] = std::move(f);
    }
  std::erase_if(failures, [&](const auto& kv) {
    const auto m = chosen.find(kv.first);
    return m != chosen.end() && m->second.record.indexed_at >= kv.second.failed_at;
  });

  const fs::path temp = dir / ("." + output.filename().string() + ".merge-" + std::to_string(::getpid()) + ".tmp");
  remove_with_companions(temp);
  try {
    {
      LibraryStore out = LibraryStore::open(temp, OpenMode::kReadWrite);
      for (const auto& [key, value] : meta) out.meta_set(key, value.first);
      const std::size_t total = chosen.size();
      std::size_t done = 0;
      if (progress) progress(0, total);
      for (const auto& [path, copy] : chosen) {
        out.put_model(copy.record, stores[copy.input].get_blobs(copy.record.id), Stamp::kAsGiven);
        ++result.models;
        if (progress) progress(++done, total);
      }
      for (const auto& [path, f] : failures) out.record_failure(f, Stamp::kAsGiven);
      result.failures = static_cast<int>(failures.size());
      result.graph = update_stored_graph(out);
    }  // closed: the -wal is checkpointed into the file and removed
    stores.clear();
    if (output_exists) settle_wal(output);
    fs::rename(temp, output, ec);
    if (ec)
      throw InputError("library merge: cannot move " + quoted(temp) + " to " + quoted(output) + ": " + ec.message());
  } catch (...) {
    remove_with_companions(temp);
    throw;
  }
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace inspire
