#include "library/stored_graph.h"

#include <tbb/parallel_for.h>

#include <bit>
#include <chrono>
#include <cstring>
#include <mutex>
#include <unordered_map>

#include "core/error.h"
#include "search/global_index.h"

namespace inspire {

namespace {

constexpr char kMagic[4] = {'I', 'N', 'G', 'R'};
constexpr std::uint32_t kVersion = 1;

class Writer {
 public:
  void u8(std::uint8_t v) { b_.push_back(v); }
  void u32(std::uint32_t v) { put(v, 4); }
  void u64(std::uint64_t v) { put(v, 8); }
  void i32(std::int32_t v) { u32(static_cast<std::uint32_t>(v)); }
  void i64(std::int64_t v) { u64(static_cast<std::uint64_t>(v)); }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
  void bytes(const char* p, std::size_t n) { b_.insert(b_.end(), p, p + n); }
  std::vector<std::uint8_t>& out() { return b_; }

 private:
  void put(std::uint64_t v, int n) {
    for (int k = 0; k < n; ++k) b_.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
  }
  std::vector<std::uint8_t> b_;
};

class Reader {
 public:
  Reader(const std::uint8_t* p, std::size_t n) : p_(p), n_(n) {}
  std::uint8_t u8() { return static_cast<std::uint8_t>(get(1)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(get(4)); }
  std::uint64_t u64() { return get(8); }
  std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
  std::int64_t i64() { return static_cast<std::int64_t>(u64()); }
  float f32() { return std::bit_cast<float>(u32()); }
  void need(std::size_t k) const {
    if (n_ - at_ < k) throw InputError("damaged neighbourhood graph: truncated");
  }
  std::size_t at() const { return at_; }
  const std::uint8_t* here() const { return p_ + at_; }
  void skip(std::size_t k) {
    need(k);
    at_ += k;
  }

 private:
  std::uint64_t get(int k) {
    need(static_cast<std::size_t>(k));
    std::uint64_t v = 0;
    for (int i = 0; i < k; ++i) v |= std::uint64_t{p_[at_ + static_cast<std::size_t>(i)]} << (8 * i);
    at_ += static_cast<std::size_t>(k);
    return v;
  }
  const std::uint8_t* p_;
  std::size_t n_;
  std::size_t at_ = 0;
};

// Whether `stored` was built over exactly `models` (same ids in the same order, same d3).
bool same_models(const StoredGraph& stored, const LibrarySignatures& models) {
  return stored.model_ids.size() == models.records.size() && stored.d3_checksums == models.d3_checksums &&
         std::equal(stored.model_ids.begin(), stored.model_ids.end(), models.records.begin(),
                    [](std::int64_t id, const ModelRecord& r) { return id == r.id; });
}

}  // namespace

std::vector<std::uint8_t> stored_graph_to_bytes(const StoredGraph& s) {
  const NeighbourhoodGraph& g = s.graph;
  const auto n = static_cast<std::size_t>(g.size());
  if (s.model_ids.size() != n || s.d3_checksums.size() != n)
    throw std::invalid_argument("stored_graph_to_bytes: one model id and checksum per graph model needed");
  Writer w;
  w.bytes(kMagic, 4);
  w.u32(kVersion);
  w.u32(static_cast<std::uint32_t>(n));
  w.u32(static_cast<std::uint32_t>(g.kept()));
  const RerankOptions& o = g.options();
  w.u8(o.enabled ? 1 : 0);
  w.i32(o.neighbours);
  w.f32(o.weight_scale);
  w.f32(o.raw_weight);
  w.f32(g.median_distance());
  for (std::size_t i = 0; i < n; ++i) {
    w.i64(s.model_ids[i]);
    w.u64(s.d3_checksums[i]);
  }
  for (int v : g.neighbours()) w.i32(v);
  for (float v : g.similarities()) w.f32(v);
  std::vector<std::uint8_t>& b = w.out();
  const std::uint64_t sum = signature_checksum(b.data(), b.size());
  for (int k = 0; k < 8; ++k) b.push_back(static_cast<std::uint8_t>(sum >> (8 * k)));
  return std::move(b);
}

StoredGraph stored_graph_from_bytes(const std::vector<std::uint8_t>& bytes) {
  if (bytes.size() < 8 + 4) throw InputError("damaged neighbourhood graph: truncated");
  const std::size_t body = bytes.size() - 8;
  std::uint64_t sum = 0;
  for (int k = 0; k < 8; ++k) sum |= std::uint64_t{bytes[body + static_cast<std::size_t>(k)]} << (8 * k);
  if (std::memcmp(bytes.data(), kMagic, 4) != 0) throw InputError("damaged neighbourhood graph: not one");
  if (signature_checksum(bytes.data(), body) != sum) throw InputError("damaged neighbourhood graph: checksum mismatch");
  Reader r(bytes.data(), body);
  r.skip(4);
  const std::uint32_t version = r.u32();
  if (version != kVersion)
    throw InputError("neighbourhood graph of version " + std::to_string(version) + " (this build reads " +
                     std::to_string(kVersion) + ")");
  const std::uint32_t n = r.u32();
  const std::uint32_t kept = r.u32();
  RerankOptions o;
  o.enabled = r.u8() != 0;
  o.neighbours = r.i32();
  o.weight_scale = r.f32();
  o.raw_weight = r.f32();
  const float median = r.f32();
  // Sizes checked against the bytes before anything is allocated.
  const std::size_t cells = static_cast<std::size_t>(n) * kept;
  if (n > (1u << 30) || kept > 1024 || body - r.at() != static_cast<std::size_t>(n) * 16 + cells * 8)
    throw InputError("damaged neighbourhood graph: sizes do not match its length");
  StoredGraph s;
  s.model_ids.resize(n);
  s.d3_checksums.resize(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    s.model_ids[i] = r.i64();
    s.d3_checksums[i] = r.u64();
    if (i > 0 && s.model_ids[i] <= s.model_ids[i - 1]) throw InputError("damaged neighbourhood graph: ids out of order");
  }
  std::vector<int> neighbours(cells);
  std::vector<float> sims(cells);
  for (auto& v : neighbours) v = r.i32();
  for (auto& v : sims) v = r.f32();
  s.graph = NeighbourhoodGraph::from_parts(static_cast<int>(n), static_cast<int>(kept), std::move(neighbours),
                                           std::move(sims), median, o);
  return s;
}

std::optional<NeighbourhoodGraph> read_stored_graph(const LibraryStore& store, const LibrarySignatures& models,
                                                    const RerankOptions& options, std::string* why_not) {
  auto no = [&](const std::string& why) -> std::optional<NeighbourhoodGraph> {
    if (why_not) *why_not = why;
    return std::nullopt;
  };
  const auto blob = store.get_library_blob(kLibraryBlobGraph);
  if (!blob) return no("none stored");
  StoredGraph s;
  try {
    s = stored_graph_from_bytes(*blob);
  } catch (const InputError& e) {
    return no(e.what());
  }
  if (!(s.graph.options() == options)) return no("stored with other re-ranking options");
  if (!same_models(s, models)) return no("stored for other models (the library changed since)");
  return std::move(s.graph);
}

const char* to_string(GraphUpdateResult::Action a) {
  switch (a) {
    case GraphUpdateResult::Action::kCurrent: return "current";
    case GraphUpdateResult::Action::kUpdated: return "updated";
    case GraphUpdateResult::Action::kBuilt: return "built";
  }
  return "?";
}

GraphUpdateResult update_stored_graph(LibraryStore& store, const GraphUpdateOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  GraphUpdateResult result;
  const LibrarySignatures lib = read_library_signatures(store);
  const int n = static_cast<int>(lib.records.size());
  result.models = n;

  std::optional<StoredGraph> previous;
  if (const auto blob = store.get_library_blob(kLibraryBlobGraph)) {
    try {
      previous = stored_graph_from_bytes(*blob);
    } catch (const InputError&) {
      // A damaged graph is built again.
    }
  }
  auto finish = [&](GraphUpdateResult::Action action) {
    result.action = action;
    result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return result;
  };
  if (previous && !options.rebuild && previous->graph.options() == options.rerank && same_models(*previous, lib))
    return finish(GraphUpdateResult::Action::kCurrent);

  // Rows of the fused similarity LibraryIndex ranks by (search/global_index.h).
  auto make_index = [&](int first, int stride) {
    GlobalIndex index;
    for (int j = first; j < n; j += stride) {
      const auto k = static_cast<std::size_t>(j);
      index.add(lib.d3[k], lib.d2[k], lib.panorama[k]);
    }
    index.commit();
    return index;
  };
  auto row_of = [&](const GlobalIndex& index, int i) {
    const auto k = static_cast<std::size_t>(i);
    return index.scan(lib.d3[k], Signature(), lib.panorama[k]);
  };
  const GlobalIndex index = make_index(0, 1);
  const NeighbourhoodGraph::RowFn row = [&](int i) { return row_of(index, i); };

  // The median's sampled pairs of a row all lie in one residue class of positions modulo the
  // stride, so one small index per class answers a strided row with n / stride similarities.
  std::vector<GlobalIndex> classes;
  std::once_flag classes_made;
  int class_stride = 1;
  const NeighbourhoodGraph::StridedRowFn strided = [&](int i, int first, int stride) {
    std::call_once(classes_made, [&] {
      class_stride = stride;
      for (int c = 0; c < stride; ++c) classes.push_back(make_index(c, stride));
    });
    if (stride != class_stride) throw std::logic_error("update_stored_graph: the median's stride changed within one update");
    const std::vector<float> all = row_of(classes[static_cast<std::size_t>(first % stride)], i);
    return std::vector<float>(all.begin() + first / stride, all.end());
  };

  NeighbourhoodGraph graph;
  GraphUpdateResult::Action action = GraphUpdateResult::Action::kBuilt;
  if (previous && !options.rebuild && previous->graph.options() == options.rerank) {
    std::unordered_map<std::int64_t, std::size_t> previous_pos;
    for (std::size_t p = 0; p < previous->model_ids.size(); ++p) previous_pos.emplace(previous->model_ids[p], p);
    std::vector<int> previous_of(static_cast<std::size_t>(n), -1);
    for (std::size_t i = 0; i < lib.records.size(); ++i) {
      const auto it = previous_pos.find(lib.records[i].id);
      if (it != previous_pos.end() && previous->d3_checksums[it->second] == lib.d3_checksums[i])
        previous_of[i] = static_cast<int>(it->second);
    }
    NeighbourhoodGraph::UpdateStats st;
    graph = NeighbourhoodGraph::update(previous->graph, previous_of, n, row, strided, options.rerank, &st);
    result.rows_scanned = st.rows_scanned;
    result.strided_similarities = st.strided_similarities;
    if (!st.rebuilt) action = GraphUpdateResult::Action::kUpdated;
  } else {
    graph = NeighbourhoodGraph::build(n, row, options.rerank);
    result.rows_scanned = n;
  }
  StoredGraph out;
  out.model_ids.reserve(lib.records.size());
  for (const ModelRecord& r : lib.records) out.model_ids.push_back(r.id);
  out.d3_checksums = lib.d3_checksums;
  out.graph = std::move(graph);
  store.put_library_blob(kLibraryBlobGraph, stored_graph_to_bytes(out));
  return finish(action);
}

}  // namespace inspire
