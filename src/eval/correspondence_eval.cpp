#include "eval/correspondence_eval.h"

#include "descriptors/local_recipe.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <ctime>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <thread>

#include "core/error.h"
#include "geometry/normalize.h"
#include "io/load_mesh.h"
#include "library/indexer.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

// CPU time of the calling thread: single-core figures that other processes on the machine do
// not inflate the way they inflate wall time.
double thread_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

struct Shape {
  bool ok = false;
  LocalSignatures query;   // as computed online (a query's signatures never hit the store)
  LocalSignatures stored;  // made again from its recipe (as a library model's: LocalRecipe::make)
  std::size_t blob_bytes = 0;
  double signature_ms = 0, decode_ms = 0;
  long long agree = 0, decided = 0;  // orientation agreement with the SDF's inside test
};

Shape prepare(const fs::path& path, const CorrespondenceEvalOptions& o) {
  Shape s;
  try {
    Mesh mesh = load_mesh(path).mesh;
    normalize_to_unit_cube(mesh);
    SampleSet samples = sample_surface(mesh, o.sampling);
    if (samples.size() < 2) return s;
    ShapeDiameterOptions sdo = o.sdf;
    sdo.parallel = false;
    const ShapeDiameterResult sd = compute_shape_diameter(mesh, samples, sdo);
    LocalSignatureOptions lo = o.signature;
    lo.threads = 1;
    const double t0 = thread_ms();
    LocalSignatureResult lr = compute_local_signatures(samples, lo);
    s.signature_ms = thread_ms() - t0;
    if (lo.orientation == NormalOrientation::kAuto && !sdo.orient_normals) {
      for (int i = 0; i < samples.size(); ++i) {
        const signed char in = sd.inward[static_cast<std::size_t>(i)];
        if (in == 0) continue;
        ++s.decided;
        // inward -1: the stored normal points out (sign +1 expected).
        s.agree += (lr.normal_sign[static_cast<std::size_t>(i)] == (in < 0 ? 1 : -1));
      }
    }
    const std::vector<std::uint8_t> blob = LocalRecipe(lo, lr.normal_sign).to_bytes();
    s.blob_bytes = blob.size();
    const double t1 = thread_ms();
    s.stored = LocalRecipe::from_bytes(blob).make(samples, 1);
    s.decode_ms = thread_ms() - t1;
    s.query = std::move(lr.signatures);
    s.ok = true;
  } catch (const std::exception&) {
    s.ok = false;
  }
  return s;
}

struct PairStats {
  double recall = 0, recall_index = 0, rel = 0, max_rel = 0;
  double exact_ms = 0, approx_ms = 0, project_ms = 0, scan_ms = 0, rerank_ms = 0;
  long long exact_pairs = 0;
  int samples = 0;
};

PairStats compare_pair(const CorrespondenceIndex& index, const LocalSignatures& model) {
  PairStats p;
  const double t0 = thread_ms();
  const CorrespondenceResult ex = correspondence_exact(model, index.query(), 1);
  const double t1 = thread_ms();
  CorrespondenceStats st;
  const CorrespondenceResult ap = index.match(model, &st);
  const double t2 = thread_ms();
  p.exact_ms = t1 - t0;
  p.approx_ms = t2 - t1;
  p.project_ms = st.project_ms;
  p.scan_ms = st.scan_ms;
  p.rerank_ms = st.rerank_ms;
  p.exact_pairs = st.exact_pairs;
  const int n = model.size();
  p.samples = n;
  int hit = 0, hit_index = 0;
  double rel = 0;
  for (int i = 0; i < n; ++i) {
    const float e = ex.score[static_cast<std::size_t>(i)], a = ap.score[static_cast<std::size_t>(i)];
    hit += (a >= e);  // the approximate pick is an exact cor, so a >= e means it attains the max
    hit_index += (ap.best_match[static_cast<std::size_t>(i)] == ex.best_match[static_cast<std::size_t>(i)]);
    const double r = e > 0 ? std::max(0.0, static_cast<double>(e - a) / e) : 0.0;
    rel += r;
    p.max_rel = std::max(p.max_rel, r);
  }
  if (n > 0) {
    p.recall = static_cast<double>(hit) / n;
    p.recall_index = static_cast<double>(hit_index) / n;
    p.rel = rel / n;
  }
  return p;
}

}  // namespace

CorrespondenceEvalResult evaluate_correspondence(const fs::path& lpsb_dir, const CorrespondenceEvalOptions& o,
                                                 const ProgressFn& progress) {
  if (!fs::is_directory(lpsb_dir)) throw InputError(lpsb_dir.string() + ": not a folder");
  if (o.query_dir && !fs::is_directory(*o.query_dir)) throw InputError(o.query_dir->string() + ": not a folder");
  if (o.max_queries < 1) throw InputError("eval correspondence: max_queries must be >= 1");
  if (o.models_per_query < 1) throw InputError("eval correspondence: models_per_query must be >= 1");
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));

  const std::vector<fs::path> lib = collect_mesh_files({lpsb_dir});
  if (lib.empty()) throw InputError(lpsb_dir.string() + ": no mesh files found");
  const std::vector<fs::path> qfiles = o.query_dir ? collect_mesh_files({*o.query_dir}) : lib;
  if (qfiles.empty()) throw InputError(o.query_dir->string() + ": no mesh files found");
  auto cls = [](const fs::path& p) { return p.parent_path().filename().string(); };

  // Queries: every k-th file. Models: alternately of the query's class and of another class.
  std::vector<std::size_t> picks;
  const int nq = std::min<int>(o.max_queries, static_cast<int>(qfiles.size()));
  for (int k = 0; k < nq; ++k) picks.push_back(static_cast<std::size_t>(static_cast<double>(k) * qfiles.size() / nq));
  struct Job {
    std::size_t query;               // index into qfiles
    std::vector<std::size_t> models; // indices into lib
  };
  std::vector<Job> jobs;
  for (std::size_t q : picks) {
    std::vector<std::size_t> same, other;
    for (std::size_t m = 0; m < lib.size(); ++m) {
      if (fs::weakly_canonical(lib[m]) == fs::weakly_canonical(qfiles[q])) continue;
      (cls(lib[m]) == cls(qfiles[q]) ? same : other).push_back(m);
    }
    std::mt19937_64 rng(o.seed * 0x9e3779b97f4a7c15ull + q);
    std::shuffle(same.begin(), same.end(), rng);
    std::shuffle(other.begin(), other.end(), rng);
    Job j{q, {}};
    std::size_t a = 0, b = 0;
    for (int k = 0; k < o.models_per_query; ++k) {
      const bool want_same = k % 2 == 0;
      if ((want_same && a < same.size()) || b >= other.size()) {
        if (a < same.size()) j.models.push_back(same[a++]);
      } else {
        j.models.push_back(other[b++]);
      }
    }
    if (!j.models.empty()) jobs.push_back(std::move(j));
  }
  if (jobs.empty()) throw InputError(lpsb_dir.string() + ": needs at least two shapes to pair");

  // Every shape that takes part, prepared once (in parallel).
  std::map<fs::path, std::size_t> slot;
  std::vector<fs::path> shapes;
  auto add = [&](const fs::path& p) {
    if (slot.emplace(p, shapes.size()).second) shapes.push_back(p);
  };
  for (const Job& j : jobs) {
    add(qfiles[j.query]);
    for (std::size_t m : j.models) add(lib[m]);
  }
  std::size_t total = shapes.size();
  for (const Job& j : jobs) total += j.models.size();
  std::atomic<std::size_t> done{0};
  std::vector<Shape> prepared(shapes.size());
  tbb::parallel_for(std::size_t{0}, shapes.size(), [&](std::size_t i) {
    prepared[i] = prepare(shapes[i], o);
    if (progress) progress(++done, total);
  });

  CorrespondenceEvalResult res;
  res.samples = o.sampling.count;
  res.shapes = static_cast<int>(shapes.size());
  double sig_ms = 0, dec_ms = 0, bytes = 0, mem = 0;
  long long agree = 0, decided = 0;
  int ok = 0;
  for (const Shape& s : prepared) {
    if (!s.ok) {
      ++res.failed;
      continue;
    }
    ++ok;
    sig_ms += s.signature_ms;
    dec_ms += s.decode_ms;
    bytes += static_cast<double>(s.blob_bytes);
    mem += static_cast<double>(s.stored.memory_bytes());
    res.max_storage_bytes = std::max(res.max_storage_bytes, static_cast<double>(s.blob_bytes));
    agree += s.agree;
    decided += s.decided;
  }
  if (ok < 2) throw InputError(lpsb_dir.string() + ": fewer than two shapes could be prepared");
  res.signature_ms = sig_ms / ok;
  res.decode_ms = dec_ms / ok;
  res.storage_bytes_per_model = bytes / ok;
  res.memory_bytes_per_model = mem / ok;
  if (decided > 0) res.orientation_agreement = static_cast<double>(agree) / static_cast<double>(decided);

  // Pairs, in parallel over queries; each pair's exact and approximate runs on one thread.
  CorrespondenceIndexOptions io = o.index;
  io.threads = 1;
  std::mutex mu;
  std::vector<PairStats> all;
  double build_ms = 0;
  int built = 0;
  tbb::parallel_for(std::size_t{0}, jobs.size(), [&](std::size_t ji) {
    const Job& j = jobs[ji];
    const Shape& q = prepared[slot.at(qfiles[j.query])];
    if (!q.ok) {
      if (progress) progress(done += j.models.size(), total);
      return;
    }
    const double t0 = thread_ms();
    const CorrespondenceIndex index(q.query, io);
    const double t1 = thread_ms();
    std::vector<PairStats> mine;
    for (std::size_t m : j.models) {
      const Shape& s = prepared[slot.at(lib[m])];
      if (s.ok) mine.push_back(compare_pair(index, s.stored));
      if (progress) progress(++done, total);
    }
    std::lock_guard<std::mutex> lock(mu);
    build_ms += t1 - t0;
    ++built;
    all.insert(all.end(), mine.begin(), mine.end());
  });

  res.queries = built;
  res.count = static_cast<int>(all.size());
  if (all.empty()) return res;
  res.build_ms = build_ms / built;
  res.min_recall = 1.0;
  double exact = 0, approx = 0, proj = 0, scan = 0, rerank = 0, cand = 0, samples = 0;
  for (const PairStats& p : all) {
    res.recall += p.recall;
    res.recall_index += p.recall_index;
    res.mean_rel_error += p.rel;
    res.min_recall = std::min(res.min_recall, p.recall);
    res.max_rel_error = std::max(res.max_rel_error, p.max_rel);
    exact += p.exact_ms;
    approx += p.approx_ms;
    proj += p.project_ms;
    scan += p.scan_ms;
    rerank += p.rerank_ms;
    cand += static_cast<double>(p.exact_pairs);
    samples += p.samples;
  }
  const double n = static_cast<double>(all.size());
  res.recall /= n;
  res.recall_index /= n;
  res.mean_rel_error /= n;
  res.ms_per_pair = approx / n;
  res.exact_ms_per_pair = exact / n;
  res.speedup = approx > 0 ? exact / approx : 0;
  res.project_ms = proj / n;
  res.scan_ms = scan / n;
  res.rerank_ms = rerank / n;
  res.candidates_per_sample = samples > 0 ? cand / samples : 0;
  return res;
}

nlohmann::json to_json(const CorrespondenceEvalResult& r) {
  return {{"recall", r.recall},
          {"mean_rel_error", r.mean_rel_error},
          {"speedup", r.speedup},
          {"ms_per_pair", r.ms_per_pair},
          {"count", r.count},
          {"recall_index", r.recall_index},
          {"min_recall", r.min_recall},
          {"max_rel_error", r.max_rel_error},
          {"exact_ms_per_pair", r.exact_ms_per_pair},
          {"project_ms", r.project_ms},
          {"scan_ms", r.scan_ms},
          {"rerank_ms", r.rerank_ms},
          {"candidates_per_sample", r.candidates_per_sample},
          {"build_ms", r.build_ms},
          {"signature_ms", r.signature_ms},
          {"decode_ms", r.decode_ms},
          {"storage_bytes_per_model", r.storage_bytes_per_model},
          {"max_storage_bytes", r.max_storage_bytes},
          {"memory_bytes_per_model", r.memory_bytes_per_model},
          {"orientation_agreement", r.orientation_agreement},
          {"queries", r.queries},
          {"shapes", r.shapes},
          {"failed", r.failed},
          {"samples", r.samples}};
}

}  // namespace inspire
