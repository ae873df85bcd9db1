#include "library/indexer.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <map>
#include <atomic>
#include <chrono>
#include <mutex>
#include <optional>
#include <system_error>

#include "core/error.h"
#include "geometry/normalize.h"
#include "geometry/ray_scene.h"
#include "sampling/sample_blob.h"
#include "io/load_mesh.h"
#include "library/file_hash.h"
#include "library/model_blobs.h"
#include "library/removal_d3.h"
#include "library/segment_labels.h"
#include "library/store.h"
#include "descriptors/local_recipe.h"

namespace inspire {
namespace fs = std::filesystem;

std::vector<fs::path> collect_mesh_files(const std::vector<fs::path>& inputs) {
  std::vector<fs::path> files;
  for (const fs::path& in : inputs) {
    std::error_code ec;
    if (fs::is_directory(in, ec)) {
      for (fs::recursive_directory_iterator it(in, fs::directory_options::skip_permission_denied, ec), end;
           !ec && it != end; it.increment(ec))
        if (it->is_regular_file(ec) && is_mesh_file(it->path())) files.push_back(fs::absolute(it->path()).lexically_normal());
      if (ec) throw InputError(in.string() + ": cannot list folder (" + ec.message() + ")");
    } else if (fs::exists(in, ec)) {
      files.push_back(fs::absolute(in).lexically_normal());
    } else {
      throw InputError(in.string() + ": no such file or folder");
    }
  }
  std::sort(files.begin(), files.end());
  files.erase(std::unique(files.begin(), files.end()), files.end());
  return files;
}

namespace {

// Model `id`'s stored segments, or nullopt when they are missing or damaged (then made again
// by the library stages, with the local and removal signatures).
std::optional<SegmentLabels> stored_segments(const LibraryStore& store, std::int64_t id) {
  const auto blob = store.get_blob(id, kBlobSegments);
  if (!blob) return std::nullopt;
  try {
    return segment_labels_from_bytes(*blob);
  } catch (const InputError&) {
    return std::nullopt;
  }
}

// Whether model `id`'s stored removal signatures are readable, were made with `wanted` and fit
// its stored segments `segments` (RemovalSignatures::fits, as SuggestionLibrary::load takes
// them); an unreadable blob, one of other options or of another segmentation is made again
// from the stored samples and segments.
bool removal_current(const LibraryStore& store, std::int64_t id, const RemovalOptions& wanted, const SegmentLabels& segments) {
  const auto blob = store.get_blob(id, kBlobRemoval);
  if (!blob) return false;
  try {
    const RemovalSignatures r = RemovalSignatures::from_bytes(*blob);
    return r.options == wanted && r.fits(segments.sample_segment);
  } catch (const InputError&) {
    return false;
  }
}

// Whether the blob of `kind` decodes with `decode` (false: missing or damaged).
template <class Decode>
bool blob_decodes(const LibraryStore& store, std::int64_t id, const char* kind, Decode decode) {
  const auto blob = store.get_blob(id, kind);
  if (!blob) return false;
  try {
    decode(*blob);
    return true;
  } catch (const InputError&) {
    return false;
  }
}

// Whether the signatures and samples every model has (what analyze_mesh makes) are readable;
// a model failing this is analyzed again from its file.
bool base_blobs_intact(const LibraryStore& store, std::int64_t id) {
  auto signature = [](const std::vector<std::uint8_t>& b) { Signature::from_bytes(b); };
  return blob_decodes(store, id, kBlobD3, signature) && blob_decodes(store, id, kBlobD2, signature) &&
         blob_decodes(store, id, kBlobSamples, [](const std::vector<std::uint8_t>& b) { samples_from_bytes(b); });
}

bool local_intact(const LibraryStore& store, std::int64_t id) {
  return blob_decodes(store, id, kBlobLocal, [](const std::vector<std::uint8_t>& b) { LocalSignatures::from_bytes(b); });
}

// Whether model `id`'s local signature recipe is readable and made for its stored samples.
bool recipe_intact(const LibraryStore& store, std::int64_t id) {
  const auto samples = store.get_blob(id, kBlobSamples);
  return samples && blob_decodes(store, id, kBlobLocalRecipe, [&](const std::vector<std::uint8_t>& b) {
           if (LocalRecipe::from_bytes(b).size() != samples_from_bytes(*samples).size())
             throw InputError("recipe of another sample count");
         });
}

// What an unchanged model of an older library still needs (IndexResult::upgraded).
struct Upgrade {
  bool stages = false;      // segments, recipe and removal signatures: the library stages on the mesh
  bool recipe = false;      // only the local signature recipe (its stored signatures are whole)
  bool removal = false;     // the removal signatures (from the stored samples and segments)
  bool drop_local = false;  // delete its stored local signatures (the recipe replaces them)
  bool any() const { return stages || recipe || removal || drop_local; }
};

// Whether model `id`'s stored panorama is readable and made with `wanted`.
bool panorama_current(const LibraryStore& store, std::int64_t id, const PanoramaOptions& wanted) {
  const auto blob = store.get_blob(id, kBlobPanorama);
  if (!blob) return false;
  try {
    return Panorama::from_bytes(*blob).options == wanted;
  } catch (const InputError&) {
    return false;
  }
}

// Adds a panorama to every model of `files` in the library whose panorama is missing, damaged
// or of other options: from its file (loaded, moved into its stored unit-cube transform) and
// its stored samples, in parallel; the signatures and stages stored are kept. Returns how many
// were added; a file that cannot be read is reported and its model left as it is.
int add_missing_panoramas(LibraryStore& store, const std::vector<fs::path>& files, const PanoramaOptions& options,
                          const std::function<void(const std::string& path, const std::string& message)>& report) {
  std::vector<ModelRecord> todo;
  for (const fs::path& f : files)
    if (const auto rec = store.find_by_path(f.string()); rec && !panorama_current(store, rec->id, options)) todo.push_back(*rec);
  std::atomic<int> added{0};
  tbb::parallel_for(std::size_t{0}, todo.size(), [&](std::size_t i) {
    const ModelRecord& rec = todo[i];
    try {
      const auto samples = store.get_blob(rec.id, kBlobSamples);
      if (!samples) throw InputError("stored samples are missing; re-index with --force");
      Mesh mesh = load_mesh(rec.path).mesh;
      apply_transform(mesh, rec.transform);
      const Panorama p = compute_panorama(RayScene(mesh), samples_from_bytes(*samples), options, false);
      store.add_blobs(rec.id, {{kBlobPanorama, p.to_bytes()}});
      ++added;
    } catch (const InputError& e) {
      report(rec.path, std::string("panorama not added: ") + e.what());
    }
  });
  return added;
}

}  // namespace

IndexResult index_library(const std::vector<fs::path>& inputs, const fs::path& library, const IndexOptions& options,
                          const ProgressFn& progress, const std::function<void(const IndexFileError&)>& on_error) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<fs::path> files = collect_mesh_files(inputs);
  IndexResult result;
  if (options.shard.sharded()) {
    const std::size_t all = files.size();
    std::erase_if(files, [&](const fs::path& f) { return !in_shard(f, options.shard); });
    result.other_shards = static_cast<int>(all - files.size());
  }
  LibraryStore store = LibraryStore::open(library, OpenMode::kReadWrite);

  // A library analyzed with other settings is re-analyzed whole.
  const std::string fingerprint = analysis_fingerprint(options.analyze);
  const bool settings_changed = store.meta_get("analysis").value_or(fingerprint) != fingerprint;
  store.meta_set("analysis", fingerprint);
  store.meta_set("samples", std::to_string(options.analyze.sampling.count));
  // Segments of another segmentation (a library made before shell parts: "v1") are made again
  // with the other library stages from the stored samples; recorded once the run is through.
  const std::string segmentation = segmentation_fingerprint(options.analyze.segmentation);
  const bool segmentation_changed = store.meta_get("segmentation").value_or("v1") != segmentation;

  struct Job {
    fs::path path;
    std::string hash;
    bool existed;
    std::int64_t upgrade_id = 0;  // > 0: unchanged model that only lacks some library stages
    Upgrade upgrade;              // ... which
    bool repair = false;          // unchanged, but its stored signatures or samples are damaged
  };
  std::vector<Job> jobs;
  std::mutex mu;
  // A failure is recorded with the file's hash (empty when it could not be read), so later runs
  // pass the unchanged file over.
  auto report = [&](const std::string& path, const std::string& hash, const std::string& message) {
    IndexFileError e{path, message};
    std::lock_guard<std::mutex> lock(mu);
    ++result.failed;
    result.errors.push_back(e);
    if (!hash.empty()) store.record_failure({path, hash, message});
    if (on_error) on_error(e);
  };
  std::map<std::string, FailureRecord> failed_before;
  for (FailureRecord& f : store.failures()) failed_before.emplace(f.path, std::move(f));
  for (const fs::path& f : files) {
    std::string hash;
    try {
      hash = file_hash(f);
    } catch (const std::exception& e) {
      report(f.string(), "", e.what());
      continue;
    }
    if (const auto it = failed_before.find(f.string());
        it != failed_before.end() && it->second.hash == hash && !options.retry_failed && !options.force) {
      IndexFileError e{f.string(), it->second.message, true};
      ++result.refused_before;
      result.errors.push_back(e);
      if (on_error) on_error(e);
      continue;
    }
    const auto rec = store.find_by_path(f.string());
    if (rec && rec->hash == hash && !options.force && !settings_changed) {
      if (!base_blobs_intact(store, rec->id)) {
        jobs.push_back({f, hash, true, 0, {}, true});
        continue;
      }
      const auto kinds = store.blob_kinds(rec->id);
      auto has = [&](const char* kind) { return std::count(kinds.begin(), kinds.end(), kind) > 0; };
      const std::optional<SegmentLabels> segments = has(kBlobSegments) ? stored_segments(store, rec->id) : std::nullopt;
      Upgrade u;
      if (options.analyze.library_stages) {
        const bool recipe = segments && recipe_intact(store, rec->id);
        u.stages = !segments || segmentation_changed || (!recipe && !local_intact(store, rec->id));
        u.recipe = !u.stages && !recipe;
        u.removal = !u.stages && !(has(kBlobRemoval) && removal_current(store, rec->id, options.analyze.removal, *segments));
        u.drop_local = has(kBlobLocal);
      }
      if (!u.any()) {
        ++result.unchanged;
        continue;
      }
      jobs.push_back({f, hash, true, rec->id, u});
      continue;
    }
    jobs.push_back({f, hash, rec.has_value(), 0, {}, false});
  }

  const std::size_t total = files.size();
  std::atomic<std::size_t> done{static_cast<std::size_t>(result.unchanged + result.failed + result.refused_before)};
  if (progress) progress(done, total);
  std::atomic<long long> analyzed{0};
  std::atomic<int> dropped_local{0};  // models whose stored local signatures gave way to a recipe
  double cpu_total = 0;
  const int threads = options.threads > 0 ? options.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  AnalyzeOptions per_shape = options.analyze;
  per_shape.parallel = false;  // parallel over files instead
  tbb::parallel_for(std::size_t{0}, jobs.size(), [&](std::size_t i) {
    const Job& job = jobs[i];
    try {
      if (job.upgrade_id > 0) {
        // An unchanged model of an older library: only the kinds it lacks are made, from its
        // stored samples; the signatures already stored are not recomputed.
        const auto t_up = std::chrono::steady_clock::now();
        const auto samples = store.get_blob(job.upgrade_id, kBlobSamples);
        if (!samples) throw InputError(job.path.string() + ": stored samples are missing; re-index with --force");
        const Upgrade& u = job.upgrade;
        BlobMap add;
        if (u.stages) {
          // Segments, local signature recipe and removal signatures: the library stages on the mesh.
          ShapeAnalysis a;
          a.mesh = load_mesh(job.path).mesh;
          apply_transform(a.mesh, store.find_by_id(job.upgrade_id)->transform);
          a.samples = samples_from_bytes(*samples);
          run_library_stages(a, per_shape);
          add = {{kBlobLocalRecipe, a.local_recipe.to_bytes()},
                 {kBlobSegments, segment_labels_to_bytes(a.segments)},
                 {kBlobRemoval, a.removal.to_bytes()}};
        } else {
          const SampleSet stored = samples_from_bytes(*samples);
          // The recipe of stored signatures: their normal signs from the samples alone.
          if (u.recipe) add[kBlobLocalRecipe] = LocalRecipe::of(stored, per_shape.local).to_bytes();
          if (u.removal) {
            // From the samples and segments alone (about 8 ms).
            const auto segments = store.get_blob(job.upgrade_id, kBlobSegments);
            if (!segments) throw InputError(job.path.string() + ": stored segments are missing; re-index with --force");
            add[kBlobRemoval] = removal_signatures(stored, segment_labels_from_bytes(*segments).sample_segment, per_shape.removal).to_bytes();
          }
        }
        store.add_blobs(job.upgrade_id, add, u.drop_local ? std::vector<std::string>{kBlobLocal} : std::vector<std::string>{});
        if (u.drop_local) ++dropped_local;
        std::lock_guard<std::mutex> lock(mu);
        ++result.upgraded;
        cpu_total += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_up).count();
        ++analyzed;
        const std::size_t d = ++done;
        if (progress) progress(d, total);
        return;
      }
      LoadMeshResult loaded = load_mesh(job.path);
      ModelRecord rec;
      rec.path = job.path.string();
      rec.hash = job.hash;
      rec.class_name = job.path.parent_path().filename().string();
      rec.faces = loaded.mesh.num_faces();
      rec.vertices = loaded.mesh.num_vertices();
      std::error_code ec;
      rec.file_size = static_cast<std::int64_t>(fs::file_size(job.path, ec));
      ShapeAnalysis a;
      try {
        a = analyze_mesh(std::move(loaded.mesh), per_shape);
      } catch (const InputError& e) {
        throw InputError(job.path.string() + ": " + e.what());
      }
      rec.transform = a.to_unit;
      store.put_model(rec, model_blobs(a));
      std::lock_guard<std::mutex> lock(mu);
      (job.repair ? result.repaired : job.existed ? result.updated : result.added)++;
      cpu_total += a.cpu_seconds;
      ++analyzed;
    } catch (const InputError& e) {
      // The loader's messages already name the file.
      const std::string msg = e.what();
      report(job.path.string(), job.hash,
             msg.rfind(job.path.string(), 0) == 0 ? msg.substr(job.path.string().size() + 2) : msg);
    } catch (const std::exception& e) {
      // Not the file's fault (e.g. the parser worker could not start): not recorded against it.
      report(job.path.string(), "", std::string("internal error: ") + e.what());
    }
    const std::size_t d = ++done;
    if (progress) progress(d, total);
  });
  result.cpu_seconds_per_model = analyzed > 0 ? cpu_total / static_cast<double>(analyzed) : 0;
  if (options.analyze.library_stages) store.meta_set("segmentation", segmentation);
  result.panoramas_added = add_missing_panoramas(store, files, per_shape.panorama, [&](const std::string& path, const std::string& message) {
    report(path, "", message);
  });
  // A library whose stored local signatures gave way to recipes is mostly free pages.
  if (dropped_local > 0) result.bytes_reclaimed = store.reclaim_free_space();
  if (options.store_graph) {
    // The models are written either way; a graph that cannot be stored is built at load.
    try {
      result.graph = update_stored_graph(store);
    } catch (const InputError& e) {
      result.graph_error = e.what();
    }
  }
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace inspire
