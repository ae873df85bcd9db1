#include "library/library_index.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <optional>
#include <functional>
#include <numeric>
#include <unordered_map>

#include "core/error.h"
#include "library/model_blobs.h"
#include "library/stored_graph.h"

namespace inspire {

LibraryIndex LibraryIndex::with_indices(std::vector<ModelRecord> records, std::vector<Signature> d3,
                                        std::vector<Signature> d2, std::vector<Panorama> panoramas) {
  if (!panoramas.empty() && panoramas.size() != records.size())
    throw InputError(std::to_string(panoramas.size()) + " panoramas for a library of " + std::to_string(records.size()));
  panoramas.resize(records.size());
  LibraryIndex li;
  li.records_ = std::move(records);
  li.d3_ = std::move(d3);
  li.d2_ = std::move(d2);
  li.panorama_ = std::move(panoramas);
  li.index_ = std::make_shared<GlobalIndex>();
  for (std::size_t i = 0; i < li.d3_.size(); ++i) li.index_->add(li.d3_[i], li.d2_[i], li.panorama_[i]);
  li.index_->commit();
  return li;
}

LibraryIndex LibraryIndex::from_signatures(std::vector<ModelRecord> records, std::vector<Signature> d3,
                                           std::vector<Signature> d2, const RerankOptions& rerank) {
  return from_signatures(std::move(records), std::move(d3), std::move(d2), std::vector<Panorama>{}, rerank);
}

LibraryIndex LibraryIndex::from_signatures(std::vector<ModelRecord> records, std::vector<Signature> d3,
                                           std::vector<Signature> d2, std::vector<Panorama> panoramas,
                                           const RerankOptions& rerank) {
  LibraryIndex li = with_indices(std::move(records), std::move(d3), std::move(d2), std::move(panoramas));
  const LibraryIndex& ref = li;
  li.graph_ = std::make_shared<NeighbourhoodGraph>(NeighbourhoodGraph::build(
      li.size(), [&](int i) { return ref.similarity(ref.d3(i), ref.panorama(i)); }, rerank));
  return li;
}

LibraryIndex LibraryIndex::from_signatures(std::vector<ModelRecord> records, std::vector<Signature> d3,
                                           std::vector<Signature> d2, NeighbourhoodGraph graph,
                                           std::vector<Panorama> panoramas) {
  if (graph.size() != static_cast<int>(records.size()))
    throw InputError("neighbourhood graph of " + std::to_string(graph.size()) + " models for a library of " +
                     std::to_string(records.size()));
  LibraryIndex li = with_indices(std::move(records), std::move(d3), std::move(d2), std::move(panoramas));
  li.graph_ = std::make_shared<NeighbourhoodGraph>(std::move(graph));
  return li;
}

LibraryIndex LibraryIndex::load(const LibraryStore& store, const std::function<bool(const ModelRecord&)>& keep) {
  LibrarySignatures lib = read_library_signatures(store, keep);
  std::string why;
  std::optional<NeighbourhoodGraph> stored = read_stored_graph(store, lib, RerankOptions{}, &why);
  LibraryIndex li;
  if (stored) {
    li = from_signatures(std::move(lib.records), std::move(lib.d3), std::move(lib.d2), std::move(*stored),
                         std::move(lib.panorama));
    li.graph_stored_ = true;
  } else {
    const auto t0 = std::chrono::steady_clock::now();
    li = from_signatures(std::move(lib.records), std::move(lib.d3), std::move(lib.d2), std::move(lib.panorama));
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.2f", s);
    li.graph_note_ = store.path().string() + ": re-ranking graph built at load (" + buf + " s for " +
                     std::to_string(li.size()) + " models; " + why + "); `inspire index` on the library stores it";
  }
  li.damaged_ = std::move(lib.damaged);
  return li;
}

std::vector<float> LibraryIndex::scan(const Signature& query, bool use_d2) const {
  if (records_.empty()) return {};
  return use_d2 ? index_->scan_d2(query) : index_->scan_d3(query);
}

std::vector<float> LibraryIndex::similarity(const Signature& query_d3, const Panorama& query_panorama) const {
  if (records_.empty()) return {};
  return index_->scan(query_d3, Signature(), query_panorama);
}

std::vector<float> LibraryIndex::ranking_scores(const Signature& query_d3, const Signature& query_d2,
                                                const Panorama& query_panorama, bool use_d2, bool rerank,
                                                int exclude) const {
  if (use_d2) return scan(query_d2, true);
  const std::vector<float> sim = similarity(query_d3, query_panorama);
  return rerank ? this->rerank(sim, exclude) : sim;
}

std::vector<float> LibraryIndex::ranking_scores(const Signature& query, bool use_d2, bool rerank, int exclude) const {
  return ranking_scores(query, query, Panorama(), use_d2, rerank, exclude);
}

std::vector<float> LibraryIndex::rerank(const std::vector<float>& sim, int exclude) const {
  if (!graph_ || sim.empty()) return sim;
  return graph_->rerank(sim, exclude);
}

SearchResult LibraryIndex::search(const Signature& query_d3, const Signature& query_d2,
                                  const SearchOptions& options, const Panorama& query_panorama) const {
  SearchResult r;
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<float> sim = options.use_d2 ? scan(query_d2, true) : similarity(query_d3, query_panorama);
  r.scan_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::vector<int> order;
  int excluded = -1;
  for (int i = 0; i < size(); ++i) {
    if (records_[static_cast<std::size_t>(i)].id != options.exclude_id) order.push_back(i);
    else excluded = i;
  }
  const bool reranked = options.rerank && !options.use_d2 && graph_ && !sim.empty();
  const std::vector<float> score = reranked ? graph_->rerank(sim, excluded) : sim;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return score[static_cast<std::size_t>(a)] > score[static_cast<std::size_t>(b)]; });
  std::vector<int> rank(static_cast<std::size_t>(size()), 0);
  for (std::size_t k = 0; k < order.size(); ++k) rank[static_cast<std::size_t>(order[k])] = static_cast<int>(k) + 1;
  const std::size_t pool = std::min(order.size(), static_cast<std::size_t>(std::max(options.candidates > 0 ? options.candidates : 3 * options.top, options.top)));
  // MMR weighs relevance against model-to-model D3 similarity, so relevance stays in
  // similarity units: the k-th model of the (re-)ranked order gets the k-th largest raw
  // similarity (the same values as without re-ranking, in the new order).
  std::vector<float> sorted_sim;
  for (int i : order) sorted_sim.push_back(sim[static_cast<std::size_t>(i)]);
  if (reranked) std::sort(sorted_sim.begin(), sorted_sim.end(), std::greater<float>());
  order.resize(pool);
  std::vector<float> relevance(pool);
  for (std::size_t k = 0; k < pool; ++k) relevance[k] = sorted_sim[k];
  const bool d2 = options.use_d2;
  MmrOptions mmr;
  mmr.lambda = options.lambda;
  mmr.count = options.top;
  const std::vector<int> diversified = mmr_diversify(order, relevance, [&](int a, int b) {
    return signature_similarity(d2 ? d2_[static_cast<std::size_t>(a)] : d3_[static_cast<std::size_t>(a)],
                                d2 ? d2_[static_cast<std::size_t>(b)] : d3_[static_cast<std::size_t>(b)]);
  }, mmr);
  for (int i : diversified) {
    SearchHit h;
    h.index = i;
    h.model_id = records_[static_cast<std::size_t>(i)].id;
    h.similarity = sim[static_cast<std::size_t>(i)];
    h.relevance_rank = rank[static_cast<std::size_t>(i)];
    r.hits.push_back(h);
  }
  return r;
}

}  // namespace inspire
