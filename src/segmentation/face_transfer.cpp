#include "segmentation/face_transfer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "geometry/knn.h"
#include "segmentation/alpha_expansion.h"

namespace inspire {

int remove_slivers(const FaceGraph& graph, std::vector<int>& labels, float min_area) {
  int removed = 0;
  for (int round = 0; round < 8; ++round) {
    int count = 0;
    const std::vector<int> comp = face_label_components(graph, labels, &count);
    std::vector<double> area(static_cast<size_t>(count), 0.0);
    std::vector<int> comp_label(static_cast<size_t>(count), 0);
    for (int f = 0; f < graph.num_faces; ++f) {
      area[static_cast<size_t>(comp[static_cast<size_t>(f)])] += graph.area[static_cast<size_t>(f)];
      comp_label[static_cast<size_t>(comp[static_cast<size_t>(f)])] = labels[static_cast<size_t>(f)];
    }
    // Shared boundary length between each small region and neighbouring labels.
    std::vector<std::map<int, double>> border(static_cast<size_t>(count));
    for (const auto& e : graph.edges) {
      const int a = comp[static_cast<size_t>(e.f)], b = comp[static_cast<size_t>(e.g)];
      if (a == b) continue;
      const double w = std::max(1e-12, static_cast<double>(e.length));
      if (area[static_cast<size_t>(a)] < min_area) border[static_cast<size_t>(a)][comp_label[static_cast<size_t>(b)]] += w;
      if (area[static_cast<size_t>(b)] < min_area) border[static_cast<size_t>(b)][comp_label[static_cast<size_t>(a)]] += w;
    }
    std::vector<int> order(static_cast<size_t>(count));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return area[static_cast<size_t>(a)] < area[static_cast<size_t>(b)]; });
    std::vector<int> target(static_cast<size_t>(count), -1);
    std::vector<char> changed_label_region(static_cast<size_t>(count), 0);
    int changed = 0;
    for (int c : order) {
      if (area[static_cast<size_t>(c)] >= min_area) break;
      const auto& b = border[static_cast<size_t>(c)];
      if (b.empty()) continue;
      const auto best = std::max_element(b.begin(), b.end(), [](const auto& x, const auto& y) { return x.second < y.second; });
      if (best->first == comp_label[static_cast<size_t>(c)]) continue;
      target[static_cast<size_t>(c)] = best->first;
      ++changed;
    }
    if (changed == 0) break;
    for (int f = 0; f < graph.num_faces; ++f) {
      const int t = target[static_cast<size_t>(comp[static_cast<size_t>(f)])];
      if (t >= 0) labels[static_cast<size_t>(f)] = t;
    }
    removed += changed;
  }
  return removed;
}

FaceTransferResult transfer_labels_to_faces(const Mesh& mesh, const FaceGraph& graph, const SampleSet& samples,
                                            const std::vector<int>& sample_labels, int num_labels,
                                            const FaceTransferOptions& options, const FaceVoteMirror* mirror) {
  FaceTransferResult r;
  const int nf = graph.num_faces, ns = samples.size();
  r.face_label.assign(static_cast<size_t>(nf), 0);
  if (nf == 0 || ns == 0 || static_cast<int>(sample_labels.size()) != ns) return r;
  const int L = std::max(1, num_labels);
  const size_t Ls = static_cast<size_t>(L);

  // Piece of each sample (through its source face).
  std::vector<int> sample_piece(static_cast<size_t>(ns), -1);
  std::vector<int> piece_samples(static_cast<size_t>(graph.num_pieces), 0);
  std::vector<std::vector<int>> own(static_cast<size_t>(nf));
  for (int i = 0; i < ns; ++i) {
    const int f = i < static_cast<int>(samples.face.size()) ? samples.face[static_cast<size_t>(i)] : -1;
    if (f < 0 || f >= nf) continue;
    sample_piece[static_cast<size_t>(i)] = graph.piece[static_cast<size_t>(f)];
    ++piece_samples[static_cast<size_t>(graph.piece[static_cast<size_t>(f)])];
    own[static_cast<size_t>(f)].push_back(i);
  }

  // Votes: N by L weights.
  std::vector<float> votes(static_cast<size_t>(nf) * Ls, 0.0f);
  const KnnIndex index(samples.P);
  const int k = std::max(1, std::min(options.neighbours, ns));
  const bool use_mirror = mirror && static_cast<int>(mirror->label_map.size()) == L && mirror->normal.allFinite() &&
                          std::isfinite(mirror->offset);
  auto vote = [&](const tbb::blocked_range<int>& range) {
    std::vector<int> idx(static_cast<size_t>(k));
    std::vector<float> d2(static_cast<size_t>(k));
    for (int f = range.begin(); f != range.end(); ++f) {
      float* v = votes.data() + static_cast<size_t>(f) * Ls;
      const int piece = graph.piece[static_cast<size_t>(f)];
      const int got = index.knn(graph.centroid.row(f).data(), k, idx.data(), d2.data());
      bool same_piece = false;
      if (piece_samples[static_cast<size_t>(piece)] > 0)
        for (int j = 0; j < got; ++j) same_piece = same_piece || sample_piece[static_cast<size_t>(idx[static_cast<size_t>(j)])] == piece;
      for (int j = 0; j < got; ++j) {
        const int s = idx[static_cast<size_t>(j)];
        if (same_piece && sample_piece[static_cast<size_t>(s)] != piece) continue;
        v[static_cast<size_t>(std::clamp(sample_labels[static_cast<size_t>(s)], 0, L - 1))] += 1.0f;
      }
      for (int s : own[static_cast<size_t>(f)])
        v[static_cast<size_t>(std::clamp(sample_labels[static_cast<size_t>(s)], 0, L - 1))] += options.own_sample_weight;
      if (use_mirror) {
        const Vec3 c = graph.centroid.row(f).transpose();
        const Vec3 q = c - 2.0f * (mirror->normal.dot(c) - mirror->offset) * mirror->normal;
        const int got_m = index.knn(q.data(), k, idx.data(), d2.data());
        if (got_m > 0 && d2[0] <= mirror->max_dist * mirror->max_dist)
          for (int j = 0; j < got_m; ++j) {
            const int l = std::clamp(sample_labels[static_cast<size_t>(idx[static_cast<size_t>(j)])], 0, L - 1);
            v[static_cast<size_t>(std::clamp(mirror->label_map[static_cast<size_t>(l)], 0, L - 1))] += 1.0f;
          }
      }
    }
  };
  if (options.parallel)
    tbb::parallel_for(tbb::blocked_range<int>(0, nf, 256), vote);
  else
    vote(tbb::blocked_range<int>(0, nf, 256));
  // Pieces without samples: one label for the whole piece, from the summed votes of its faces.
  std::vector<std::vector<float>> piece_votes;
  for (int f = 0; f < nf; ++f)
    if (piece_samples[static_cast<size_t>(graph.piece[static_cast<size_t>(f)])] == 0) ++r.unreached_faces;
  if (r.unreached_faces > 0) {
    piece_votes.assign(static_cast<size_t>(graph.num_pieces), {});
    for (int f = 0; f < nf; ++f) {
      const int p = graph.piece[static_cast<size_t>(f)];
      if (piece_samples[static_cast<size_t>(p)] > 0) continue;
      auto& pv = piece_votes[static_cast<size_t>(p)];
      if (pv.empty()) pv.assign(Ls, 0.0f);
      const float w = std::max(graph.area[static_cast<size_t>(f)], 1e-20f);
      for (size_t l = 0; l < Ls; ++l) pv[l] += w * votes[static_cast<size_t>(f) * Ls + l];
    }
  }
  std::vector<char> fixed(static_cast<size_t>(nf), 0);
  for (int f = 0; f < nf; ++f) {
    const float* v = votes.data() + static_cast<size_t>(f) * Ls;
    const int p = graph.piece[static_cast<size_t>(f)];
    if (piece_samples[static_cast<size_t>(p)] == 0) {
      const auto& pv = piece_votes[static_cast<size_t>(p)];
      r.face_label[static_cast<size_t>(f)] = static_cast<int>(std::max_element(pv.begin(), pv.end()) - pv.begin());
      fixed[static_cast<size_t>(f)] = 1;
    } else {
      r.face_label[static_cast<size_t>(f)] = static_cast<int>(std::max_element(v, v + L) - v);
    }
  }
  if (options.regularize && L > 1 && !graph.edges.empty()) {
    // Faces whose vote is unanimous and whose neighbours agree are fixed; the graph cut only
    // moves the boundary band (keeps it fast on large meshes).
    std::vector<char> unanimous(static_cast<size_t>(nf), 0);
    for (int f = 0; f < nf; ++f) {
      const float* v = votes.data() + static_cast<size_t>(f) * Ls;
      const float total = std::accumulate(v, v + L, 0.0f);
      unanimous[static_cast<size_t>(f)] = total > 0 && v[r.face_label[static_cast<size_t>(f)]] >= total;
    }
    for (int f = 0; f < nf; ++f) {
      if (fixed[static_cast<size_t>(f)] || !unanimous[static_cast<size_t>(f)]) continue;
      bool all = true;
      for (int e = graph.offset[static_cast<size_t>(f)]; e < graph.offset[static_cast<size_t>(f) + 1] && all; ++e) {
        const int g = graph.adj[static_cast<size_t>(e)];
        all = unanimous[static_cast<size_t>(g)] && r.face_label[static_cast<size_t>(g)] == r.face_label[static_cast<size_t>(f)];
      }
      if (all) fixed[static_cast<size_t>(f)] = 1;
    }
    std::vector<float> unary(static_cast<size_t>(nf) * Ls);
    for (int f = 0; f < nf; ++f) {
      const float* v = votes.data() + static_cast<size_t>(f) * Ls;
      const float total = std::accumulate(v, v + L, 0.0f) + options.vote_floor * static_cast<float>(L);
      for (int l = 0; l < L; ++l)
        unary[static_cast<size_t>(f) * Ls + static_cast<size_t>(l)] = -std::log((v[l] + options.vote_floor) / total);
    }
    double mean_len = 0;
    for (const auto& e : graph.edges) mean_len += e.length;
    mean_len = std::max(1e-20, mean_len / static_cast<double>(graph.edges.size()));
    std::vector<PottsEdge> edges;
    edges.reserve(graph.edges.size());
    const float sig = std::max(1e-3f, options.crease_sigma);
    for (const auto& e : graph.edges) {
      if (fixed[static_cast<size_t>(e.f)] && fixed[static_cast<size_t>(e.g)]) continue;
      const float theta = std::acos(std::clamp(e.cos_angle, -1.0f, 1.0f));
      const float crease = std::max(0.02f, std::exp(-(theta / sig) * (theta / sig)));
      const float len = static_cast<float>(std::min(4.0, e.length / mean_len));
      edges.push_back({e.f, e.g, options.smoothness * len * crease});
    }
    r.face_label = alpha_expansion(unary, L, edges, r.face_label, fixed).labels;
  }
  double total_area = 0;
  for (float a : graph.area) total_area += a;
  r.slivers_removed = remove_slivers(graph, r.face_label, static_cast<float>(options.min_region_area * total_area));
  (void)mesh;
  return r;
}

}  // namespace inspire
