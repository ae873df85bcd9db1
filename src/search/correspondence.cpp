// The public side of search/correspondence.h: exact all pairs, and CorrespondenceIndex's build
// and match as named stages over the internal pieces:
//   correspondence_features  feature map and the query's principal subspaces (step 1)
//   correspondence_dispatch  which kernel family runs (CPU and options)
//   correspondence_kernels_* projection and scan per instruction set (step 2)
//   correspondence_rerank    the bounded exact re-rank (step 3)
#include "search/correspondence.h"

#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <ctime>
#include <functional>
#include <limits>
#include <mutex>
#include <utility>

#include "core/error.h"
#include "core/parallel_blocks.h"
#include "search/correspondence_dispatch.h"
#include "search/correspondence_features.h"
#include "search/correspondence_kernels.h"
#include "search/correspondence_rerank.h"

namespace inspire {

namespace correspondence_internal {

// Everything a built index holds (CorrespondenceIndex::Impl); read-only after the build.
struct IndexState {
  LocalSignatures query;
  CorrespondenceIndexOptions options;
  int M = 0, Mp = 0;
  FeatureTable spin_table, hist_table;
  PartSpace spin, hist;
  KernelChoice kernels;     // instruction sets used (options.simd, capped by the CPU)
  Int8Part spin8, hist8;    // the query's 8-bit coordinates (kernels.int8 only)
  std::vector<int> perm;    // query sample stored at position t is perm[t] (locality order)
  LocalSignatures sorted;   // the query's signatures in that order
  RerankPlan plan;          // the bounded exact re-rank (plan.ok: used)
};

}  // namespace correspondence_internal

using namespace correspondence_internal;

namespace {

// Thread CPU time in ms (the stats are single-core work, unaffected by other processes).
double cpu_now_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

void check_compatible(const LocalSignatures& model, const LocalSignatures& query) {
  if (!model.compatible(query))
    throw InputError(
        "correspondence: the library model's local signatures and the query's were computed with different "
        "settings (bins, extents, radius, SDF range or attenuation); re-index the library");
}

void check_options(const CorrespondenceIndexOptions& options) {
  if (options.candidates < 1) throw InputError("correspondence index: candidates must be >= 1");
  if (options.spin_dims < 1 || options.hist_dims < 1) throw InputError("correspondence index: dims must be >= 1");
  if (options.threads < 0) throw InputError("correspondence index: threads must be >= 0");
  if (options.feature_order < 0 || options.feature_order > 3) throw InputError("correspondence index: feature_order must be in [0, 3]");  // width <= 7
  if (!(options.feature_period > 0) || !std::isfinite(options.feature_period))
    throw InputError("correspondence index: feature_period must be positive");
}

// Runs the spin part's and the SDF-distance part's work, at once unless the build has one thread
// (the parts' subspaces are independent; the spin part is about 3/4 of the work).
template <class Spin, class Hist>
void both_parts(const CorrespondenceIndexOptions& o, const Spin& spin, const Hist& hist) {
  if ((o.build_threads < 0 ? o.threads : o.build_threads) == 1) {
    spin();
    hist();
  } else {
    tbb::parallel_invoke(spin, hist);
  }
}

// CPU time of match()'s stages, summed over the threads that ran them (measured only when `on`).
struct StageClock {
  bool on = false;
  std::mutex mu;
  double project_ms = 0, scan_ms = 0, rerank_ms = 0;
  double start() const { return on ? cpu_now_ms() : 0.0; }
  void add(double& into, double t0) {
    if (!on) return;
    const double t1 = cpu_now_ms();
    std::lock_guard<std::mutex> lock(mu);
    into += t1 - t0;
  }
};

// Stage 1's output: every library row's coordinates in the query's subspaces.
struct ProjectedRows {
  int ds1 = 0, dh1 = 0;              // d + 1 of each part
  int Gs = 0, Gh = 0;                // 8-bit groups of each part (int8 scan only)
  std::vector<float> As, Ah;         // N x ds1, N x dh1
  std::vector<std::uint32_t> cs8, ch8;  // N x Gs, N x Gh: 8-bit codes (int8 scan only)
  std::vector<float> ts, th, ms, mh;    // N: row scales and mean terms (int8 scan only)
};

// Stage 2's output: per library row, up to k query samples (stored positions), best first.
struct CandidateLists {
  int k = 0;
  std::vector<int> cand;    // N x k
  std::vector<float> cval;  // N x k: approximate values, descending per row
  std::vector<int> ncand;   // N: how many of the k are set
};

ProjectedRows project_rows(const IndexState& m, const LocalSignatures& model, StageClock& clock) {
  const int N = model.size();
  ProjectedRows p;
  p.ds1 = m.spin.dims + 1;
  p.dh1 = m.hist.dims + 1;
  p.Gs = m.spin8.groups;
  p.Gh = m.hist8.groups;
  const bool int8 = m.kernels.int8;
  p.As.resize(static_cast<size_t>(N) * p.ds1);
  p.Ah.resize(static_cast<size_t>(N) * p.dh1);
  p.cs8.resize(int8 ? static_cast<size_t>(N) * p.Gs : 0);
  p.ch8.resize(int8 ? static_cast<size_t>(N) * p.Gh : 0);
  for (auto* v : {&p.ts, &p.th, &p.ms, &p.mh}) v->resize(static_cast<size_t>(N));
  parallel_blocks(N, m.options.threads, 256, [&](int b0, int b1) {
    const double t0 = clock.start();
    for (int i = b0; i < b1; ++i) {
      const size_t u = static_cast<size_t>(i);
      model_coords(m.kernels, model.row(i), m.spin, p.As.data() + u * p.ds1);
      model_coords(m.kernels, model.row(i), m.hist, p.Ah.data() + u * p.dh1);
      if (int8) {
        quantize_row(p.As.data() + u * p.ds1, m.spin.dims, p.Gs, p.cs8.data() + u * p.Gs, p.ts[u], p.ms[u]);
        quantize_row(p.Ah.data() + u * p.dh1, m.hist.dims, p.Gh, p.ch8.data() + u * p.Gh, p.th[u], p.mh[u]);
      }
    }
    clock.add(clock.project_ms, t0);
  });
  return p;
}

// One thread's buffers of the scan: a group of R library rows gathered in the layout the
// kernels read, and their top-k lists.
struct ScanGroup {
  int R, k, cap;
  std::vector<std::uint64_t> buf;
  std::vector<TopK> heaps;
  std::vector<TopSimd> tops;
  std::vector<std::uint32_t> gs8, gh8;
  std::vector<float> gts, gth, gms, gmh;
  std::vector<float> gAs, gAh;

  ScanGroup(int rows, int k_, const ProjectedRows& p)
      : R(rows), k(k_), cap(4 * k_), buf(static_cast<size_t>(rows) * cap), heaps(static_cast<size_t>(rows)),
        tops(static_cast<size_t>(rows)), gs8(static_cast<size_t>(rows) * p.Gs, 0x80808080u),
        gh8(static_cast<size_t>(rows) * p.Gh, 0x80808080u), gts(static_cast<size_t>(rows), 1.0f),
        gth(static_cast<size_t>(rows), 1.0f), gms(static_cast<size_t>(rows), 0.0f), gmh(static_cast<size_t>(rows), 0.0f),
        gAs(static_cast<size_t>(rows) * p.ds1, 0.0f), gAh(static_cast<size_t>(rows) * p.dh1, 0.0f) {}

  void reset_heaps() {
    for (int r = 0; r < R; ++r)
      heaps[static_cast<size_t>(r)] = TopK{k, cap, 0, -std::numeric_limits<float>::infinity(), buf.data() + static_cast<size_t>(r) * cap};
  }

  // The 8-bit scan of rows row_of(0 .. rn) (padding rows past rn have mean terms 0).
  template <class RowOf>
  void scan_int8(const IndexState& m, const ProjectedRows& p, int rn, int top_mode, const RowOf& row_of) {
    const int Gs = p.Gs, Gh = p.Gh;
    for (int r = 0; r < rn; ++r) {
      const size_t u = static_cast<size_t>(row_of(r));
      std::copy_n(p.cs8.data() + u * Gs, Gs, gs8.data() + static_cast<size_t>(r) * Gs);
      std::copy_n(p.ch8.data() + u * Gh, Gh, gh8.data() + static_cast<size_t>(r) * Gh);
      gts[static_cast<size_t>(r)] = p.ts[u];
      gth[static_cast<size_t>(r)] = p.th[u];
      gms[static_cast<size_t>(r)] = p.ms[u];
      gmh[static_cast<size_t>(r)] = p.mh[u];
    }
    for (int r = rn; r < R; ++r) gms[static_cast<size_t>(r)] = gmh[static_cast<size_t>(r)] = 0.0f;  // padding rows
    ScanArgs8 a{gs8.data(), gh8.data(), gts.data(), gth.data(), gms.data(), gmh.data(), &m.spin8, &m.hist8, m.M, m.Mp,
                heaps.data(), tops.data(), k};
    for (auto& t : tops) t.clear();
    scan_vnni(top_mode, a);
  }

  // The float scan of rows row_of(0 .. rn) (padding rows are zeros).
  template <class RowOf>
  void scan_float(const IndexState& m, const ProjectedRows& p, int rn, const ScanKernel& kernel, const RowOf& row_of) {
    const int ds1 = p.ds1, dh1 = p.dh1;
    for (int r = 0; r < R; ++r) {
      if (r < rn) {
        const size_t u = static_cast<size_t>(row_of(r));
        std::copy_n(p.As.data() + u * ds1, ds1, gAs.data() + static_cast<size_t>(r) * ds1);
        std::copy_n(p.Ah.data() + u * dh1, dh1, gAh.data() + static_cast<size_t>(r) * dh1);
      } else {
        std::fill_n(gAs.data() + static_cast<size_t>(r) * ds1, ds1, 0.0f);
        std::fill_n(gAh.data() + static_cast<size_t>(r) * dh1, dh1, 0.0f);
      }
    }
    ScanArgs a{gAs.data(), gAh.data(), ds1, dh1, m.spin.coords.data(), m.hist.coords.data(), m.M, m.Mp, heaps.data()};
    kernel.fn(a);
  }

  // Group row r's candidates into row `row` of `out`, best first.
  void collect(int r, bool from_tops, size_t row, CandidateLists& out) {
    const size_t k_ = static_cast<size_t>(k);
    int c = 0;
    if (from_tops) {
      const TopSimd& t = tops[static_cast<size_t>(r)];
      for (int l = 0; l < k; ++l)
        if (t.idx[l] >= 0) {
          out.cval[row * k_ + static_cast<size_t>(c)] = t.val[l];
          out.cand[row * k_ + static_cast<size_t>(c++)] = t.idx[l];
        }
    } else {
      TopK& h = heaps[static_cast<size_t>(r)];
      h.cut();
      std::sort(h.buf, h.buf + h.size, std::greater<std::uint64_t>());
      for (int t = 0; t < h.size; ++t) {
        out.cval[row * k_ + static_cast<size_t>(c)] = TopK::value(h.buf[t]);
        out.cand[row * k_ + static_cast<size_t>(c++)] = TopK::index(h.buf[t]);
      }
    }
    out.ncand[row] = c;
  }
};

// Stage 2: the approximate kernels of every library row against every query sample, in groups
// of R rows taken in `order`, and each row's k best.
CandidateLists scan_rows(const IndexState& m, const ProjectedRows& p, const std::vector<int>& order, StageClock& clock) {
  const int N = static_cast<int>(order.size());
  const ScanKernel kernel = scan_kernel(m.kernels.isa);
  const int R = m.kernels.int8 ? kVnniRows : kernel.rows;
  CandidateLists out;
  out.k = std::min(m.options.candidates, m.M);
  const int k = out.k;
  out.cand.resize(static_cast<size_t>(N) * k);
  out.cval.resize(static_cast<size_t>(N) * k);
  out.ncand.assign(static_cast<size_t>(N), 0);
  const int groups = (N + R - 1) / R;
  const int top_mode = !m.kernels.int8 ? 0 : (k <= 16 ? 1 : (k <= 32 ? 2 : 0));
  parallel_blocks(groups, m.options.threads, 16, [&](int g0, int g1) {
    const double t0 = clock.start();
    ScanGroup sg(R, k, p);
    for (int g = g0; g < g1; ++g) {
      const int rn = std::min(R, N - g * R);
      auto row_of = [&](int r) { return order[static_cast<size_t>(g * R + r)]; };
      sg.reset_heaps();
      if (m.kernels.int8) {
        sg.scan_int8(m, p, rn, top_mode, row_of);
      } else {
        sg.scan_float(m, p, rn, kernel, row_of);
      }
      for (int r = 0; r < rn; ++r) sg.collect(r, top_mode != 0, static_cast<size_t>(row_of(r)), out);
    }
    clock.add(clock.scan_ms, t0);
  });
  return out;
}

// Stage 3: the exact re-rank of each row's candidates, rows in the locality order (the query is
// stored in one too): consecutive rows share about a third of their candidates, which are then
// still in cache. Writes res; returns the pairs re-ranked exactly.
long long rerank_rows(const IndexState& m, const LocalSignatures& model, const CandidateLists& cl,
                      const std::vector<int>& order, CorrespondenceResult& res, StageClock& clock) {
  const int N = model.size(), k = cl.k;
  const int rerank_min = std::max(1, m.options.rerank_min);
  const float margin = m.options.rerank_margin < 0 ? std::numeric_limits<float>::infinity() : m.options.rerank_margin;
  const bool avx512 = m.kernels.isa == Isa::kAvx512;
  const std::int16_t* w = m.query.weights();
  std::atomic<long long> exact_pairs{0};
  parallel_blocks(N, m.options.threads, 256, [&](int b0, int b1) {
    const double t0 = clock.start();
    long long pairs = 0;
    for (int o = b0; o < b1; ++o) {
      const int i = order[static_cast<size_t>(o)];
      float b = -1.0f;
      int bj = std::numeric_limits<int>::max();
      const int nc = cl.ncand[static_cast<size_t>(i)];
      const int* c = cl.cand.data() + static_cast<size_t>(i) * k;
      const float* cv = cl.cval.data() + static_cast<size_t>(i) * k;
      int t = 0;
      for (; t < nc; ++t) {
        // Candidates come best first by the approximation; past the first rerank_min, stop at
        // the first whose approximate value is more than rerank_margin below the exact best.
        if (t >= rerank_min && cv[t] < b - margin) break;
        if (m.plan.ok && t + kPrefetchAhead < nc) prefetch_bound_region(m.plan, m.sorted.row(c[t + kPrefetchAhead]));
        const float v = m.plan.ok ? bounded_cor(m.plan, avx512, model.row(i), m.sorted.row(c[t]), w, b)
                                  : correspondence(model, i, m.sorted, c[t]);
        const int j = m.perm[static_cast<size_t>(c[t])];
        if (v > b || (v == b && j < bj)) {  // ties to the lowest query index
          b = v;
          bj = j;
        }
      }
      pairs += t;
      if (nc == 0) {  // every approximation was NaN: exact over all query samples
        for (int j = 0; j < m.M; ++j) best_of(model, i, m.query, &j, 1, b, bj);
        pairs += m.M;
      }
      res.score[static_cast<size_t>(i)] = b;
      res.best_match[static_cast<size_t>(i)] = bj;
    }
    exact_pairs += pairs;
    clock.add(clock.rerank_ms, t0);
  });
  return exact_pairs.load();
}

}  // namespace

// ---------------------------------------------------------------------------------------------

CorrespondenceResult correspondence_exact(const LocalSignatures& model, const LocalSignatures& query, int threads) {
  check_compatible(model, query);
  const int N = model.size(), M = query.size();
  CorrespondenceResult r;
  r.score.assign(static_cast<size_t>(N), 0.0f);
  r.best_match.assign(static_cast<size_t>(N), -1);
  if (M == 0) return r;
  // Blocks of query rows that stay in L2 while every model row of a block passes over them.
  constexpr int kQueryBlock = 128;
  parallel_blocks(N, threads, 64, [&](int begin, int end) {
    for (int q0 = 0; q0 < M; q0 += kQueryBlock) {
      const int q1 = std::min(M, q0 + kQueryBlock);
      for (int i = begin; i < end; ++i) {
        float best = r.best_match[static_cast<size_t>(i)] < 0 ? -1.0f : r.score[static_cast<size_t>(i)];
        int bj = r.best_match[static_cast<size_t>(i)] < 0 ? std::numeric_limits<int>::max() : r.best_match[static_cast<size_t>(i)];
        for (int j = q0; j < q1; ++j) {
          const float v = correspondence(model, i, query, j);
          if (v > best) {  // j increases: strict > keeps the lowest index on ties
            best = v;
            bj = j;
          }
        }
        r.score[static_cast<size_t>(i)] = best;
        r.best_match[static_cast<size_t>(i)] = bj;
      }
    }
  });
  return r;
}

struct CorrespondenceIndex::Impl : IndexState {};

CorrespondenceIndex::CorrespondenceIndex(LocalSignatures query, const CorrespondenceIndexOptions& options)
    : impl_(std::make_unique<Impl>()) {
  check_options(options);
  Impl& m = *impl_;
  m.query = std::move(query);
  m.options = options;
  m.M = m.query.size();
  m.Mp = (m.M + 15) / 16 * 16;
  if (m.M == 0) return;
  m.spin_table = make_feature_table(options.feature_order, options.feature_period);
  m.hist_table = make_feature_table(options.feature_order, options.feature_period);
  auto build_spin = [&] {
    m.spin = build_space(m.query, true, m.spin_table, options.spin_dims, options.fit_samples, options.seed, m.Mp);
  };
  auto build_hist = [&] {
    m.hist = build_space(m.query, false, m.hist_table, options.hist_dims, options.fit_samples, options.seed + 1, m.Mp);
  };
  both_parts(options, build_spin, build_hist);
  finish_build();
}

CorrespondenceIndex::CorrespondenceIndex(LocalSignatures query, const CorrespondenceIndex& basis)
    : impl_(std::make_unique<Impl>()) {
  const Impl& b = *basis.impl_;
  if (b.M == 0) {  // nothing to borrow: fit anew
    *this = CorrespondenceIndex(std::move(query), b.options);
    return;
  }
  check_compatible(query, b.query);
  Impl& m = *impl_;
  m.query = std::move(query);
  m.options = b.options;
  m.M = m.query.size();
  m.Mp = (m.M + 15) / 16 * 16;
  if (m.M == 0) return;
  m.spin_table = b.spin_table;
  m.hist_table = b.hist_table;
  auto place = [&](PartSpace& ps, const PartSpace& from, const FeatureTable& table) {
    ps.map = from.map;
    ps.table = &table;
    ps.active = from.active;
    ps.active_bits = from.active_bits;
    ps.dims = from.dims;
    ps.active_dims = from.active_dims;
    ps.U = from.U;
    ps.mu = query_mean(ps, m.query);  // the new query's values in dims the basis never saw are left out
    place_query(ps, m.query, m.Mp);
  };
  both_parts(m.options, [&] { place(m.spin, b.spin, m.spin_table); }, [&] { place(m.hist, b.hist, m.hist_table); });
  finish_build();
}

void CorrespondenceIndex::finish_build() {
  Impl& m = *impl_;
  const int Mp = m.Mp;
  const PartSpace& sp = m.spin;
  m.perm = locality_order(m.M, sp.dims, [&](int j, int k) { return sp.coords[static_cast<size_t>(k) * Mp + static_cast<size_t>(j)]; });
  permute_columns(m.spin, m.perm, m.Mp);
  permute_columns(m.hist, m.perm, m.Mp);
  m.sorted = LocalSignatures(m.query.layout(), m.M);
  for (int t = 0; t < m.M; ++t)
    std::memcpy(m.sorted.mutable_row(t), m.query.row(m.perm[static_cast<size_t>(t)]), m.query.stride() * sizeof(std::uint16_t));
  m.kernels = choose_kernels(m.options);
  m.plan = make_rerank_plan(m.query, m.kernels.isa);
  if (m.kernels.int8) {
    m.spin8 = make_int8_part(m.spin, m.M, m.Mp);
    m.hist8 = make_int8_part(m.hist, m.M, m.Mp);
  }
}

CorrespondenceIndex::~CorrespondenceIndex() = default;
CorrespondenceIndex::CorrespondenceIndex(CorrespondenceIndex&&) noexcept = default;
CorrespondenceIndex& CorrespondenceIndex::operator=(CorrespondenceIndex&&) noexcept = default;

const LocalSignatures& CorrespondenceIndex::query() const { return impl_->query; }
const CorrespondenceIndexOptions& CorrespondenceIndex::options() const { return impl_->options; }

CorrespondenceResult CorrespondenceIndex::match(const LocalSignatures& model, CorrespondenceStats* stats) const {
  const IndexState& m = *impl_;
  check_compatible(model, m.query);
  const int N = model.size();
  CorrespondenceResult res;
  res.score.assign(static_cast<size_t>(N), 0.0f);
  res.best_match.assign(static_cast<size_t>(N), -1);
  if (m.M == 0 || N == 0) return res;

  StageClock clock;
  clock.on = stats != nullptr;
  const ProjectedRows rows = project_rows(m, model, clock);
  // Rows in a locality order of their spin coordinates: consecutive rows are similar, so the
  // re-rank finds the candidates' signatures still in cache.
  const std::vector<int> order = locality_order(
      N, m.spin.dims, [&](int i, int d) { return rows.As[static_cast<size_t>(i) * rows.ds1 + static_cast<size_t>(d)]; });
  const CandidateLists candidates = scan_rows(m, rows, order, clock);
  const long long exact_pairs = rerank_rows(m, model, candidates, order, res, clock);
  if (stats) {
    stats->project_ms = clock.project_ms;
    stats->scan_ms = clock.scan_ms;
    stats->rerank_ms = clock.rerank_ms;
    stats->exact_pairs = exact_pairs;
  }
  return res;
}

}  // namespace inspire
