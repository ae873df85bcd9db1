#include "segmentation/sdf_graph_cut.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "segmentation/alpha_expansion.h"

namespace inspire {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

std::vector<double> Gmm1d::posterior(double x) const {
  const size_t k = mean.size();
  std::vector<double> p(k, 0.0);
  if (k == 0) return p;
  double best = -1e300;
  for (size_t j = 0; j < k; ++j) {
    const double d = x - mean[j];
    p[j] = std::log(std::max(weight[j], 1e-300)) - 0.5 * std::log(2 * kPi * var[j]) - 0.5 * d * d / var[j];
    best = std::max(best, p[j]);
  }
  double sum = 0;
  for (auto& v : p) sum += (v = std::exp(v - best));
  for (auto& v : p) v /= sum;
  return p;
}

Gmm1d fit_gmm_1d(const std::vector<float>& x, int k, int iterations) {
  Gmm1d g;
  const size_t n = x.size();
  if (n == 0) {
    g.weight = {1.0};
    g.mean = {0.0};
    g.var = {1.0};
    return g;
  }
  std::vector<float> sorted(x);
  std::sort(sorted.begin(), sorted.end());
  const double range = std::max(1e-6, static_cast<double>(sorted.back() - sorted.front()));
  // Variance floor: a component narrower than ~1% of the range is noise.
  const double var_floor = std::pow(0.01 * range, 2) + 1e-12;
  const size_t distinct = static_cast<size_t>(std::unique(sorted.begin(), sorted.end()) - sorted.begin());
  std::sort(sorted.begin(), sorted.end());
  k = static_cast<int>(std::clamp<size_t>(static_cast<size_t>(std::max(1, k)), 1, std::max<size_t>(1, distinct)));
  const size_t K = static_cast<size_t>(k);
  g.weight.assign(K, 1.0 / static_cast<double>(K));
  g.mean.resize(K);
  g.var.assign(K, std::max(var_floor, std::pow(range / (2.0 * static_cast<double>(K)), 2)));
  for (size_t j = 0; j < K; ++j)
    g.mean[j] = sorted[std::min(n - 1, static_cast<size_t>((static_cast<double>(j) + 0.5) / static_cast<double>(K) *
                                                          static_cast<double>(n)))];
  std::vector<double> resp(n * K), c0(K), half_inv_var(K);
  for (int it = 0; it < iterations; ++it) {
    // E step (the posterior of Gmm1d::posterior, with the per-component constants hoisted).
    for (size_t j = 0; j < K; ++j) {
      c0[j] = std::log(std::max(g.weight[j], 1e-300)) - 0.5 * std::log(2 * kPi * g.var[j]);
      half_inv_var[j] = 0.5 / g.var[j];
    }
    for (size_t i = 0; i < n; ++i) {
      double* p = resp.data() + i * K;
      double best = -1e300;
      for (size_t j = 0; j < K; ++j) {
        const double d = x[i] - g.mean[j];
        p[j] = c0[j] - d * d * half_inv_var[j];
        best = std::max(best, p[j]);
      }
      double sum = 0;
      for (size_t j = 0; j < K; ++j) sum += (p[j] = std::exp(p[j] - best));
      const double inv = 1.0 / sum;
      for (size_t j = 0; j < K; ++j) p[j] *= inv;
    }
    // M step.
    double change = 0;
    for (size_t j = 0; j < K; ++j) {
      double w = 0, m = 0;
      for (size_t i = 0; i < n; ++i) {
        w += resp[i * K + j];
        m += resp[i * K + j] * x[i];
      }
      if (w < 1e-9) {  // dead component: park it on the worst-explained point
        g.weight[j] = 1e-6;
        continue;
      }
      m /= w;
      double v = 0;
      for (size_t i = 0; i < n; ++i) v += resp[i * K + j] * (x[i] - m) * (x[i] - m);
      v = std::max(var_floor, v / w);
      change = std::max(change, std::abs(m - g.mean[j]));
      g.weight[j] = w / static_cast<double>(n);
      g.mean[j] = m;
      g.var[j] = v;
    }
    if (change < 1e-6 * range) break;
  }
  std::vector<size_t> order(K);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return g.mean[a] < g.mean[b]; });
  Gmm1d s;
  for (size_t j : order) {
    s.weight.push_back(g.weight[j]);
    s.mean.push_back(g.mean[j]);
    s.var.push_back(g.var[j]);
  }
  return s;
}

std::vector<float> normalize_sdf(const std::vector<float>& sdf, float log_alpha) {
  std::vector<float> out(sdf.size(), 0.0f);
  std::vector<float> v;
  v.reserve(sdf.size());
  for (float s : sdf)
    if (std::isfinite(s)) v.push_back(s);
  if (v.empty()) return out;
  std::sort(v.begin(), v.end());
  const float lo = v[static_cast<size_t>(0.01 * static_cast<double>(v.size() - 1))];
  const float hi = v[static_cast<size_t>(0.99 * static_cast<double>(v.size() - 1))];
  const float span = hi - lo;
  const float a = std::max(1e-6f, log_alpha);
  for (size_t i = 0; i < sdf.size(); ++i) {
    if (!std::isfinite(sdf[i]) || !(span > 0)) continue;
    const float t = std::clamp((sdf[i] - lo) / span, 0.0f, 1.0f);
    out[i] = std::log1p(a * t) / std::log1p(a);
  }
  return out;
}

SdfGraphCutResult sdf_graph_cut(const SampleSet& samples, const SampleGraph& graph, const SdfGraphCutOptions& options) {
  SdfGraphCutResult r;
  const int n = graph.num_nodes;
  if (samples.sdf.empty() || n == 0) {
    r.level.assign(static_cast<size_t>(n), 0);
    r.nsdf.assign(static_cast<size_t>(n), 0.0f);
    r.gmm = fit_gmm_1d({}, 1);
    r.cluster = label_components(graph, r.level, &r.num_clusters);
    return r;
  }
  r.nsdf = normalize_sdf(samples.sdf, options.log_alpha);
  r.gmm = fit_gmm_1d(r.nsdf, options.levels, options.em_iterations);
  const int L = static_cast<int>(r.gmm.mean.size());
  std::vector<float> unary(static_cast<size_t>(n) * static_cast<size_t>(L));
  for (int p = 0; p < n; ++p) {
    const auto post = r.gmm.posterior(r.nsdf[static_cast<size_t>(p)]);
    for (int l = 0; l < L; ++l)
      unary[static_cast<size_t>(p * L + l)] = static_cast<float>(-std::log(std::max(post[static_cast<size_t>(l)], 1e-6)));
  }
  if (options.mirror && static_cast<int>(options.mirror->size()) == n) {
    std::vector<float> sym(unary);
    for (int p = 0; p < n; ++p) {
      const int m = (*options.mirror)[static_cast<size_t>(p)];
      if (m < 0 || m >= n) continue;
      for (int l = 0; l < L; ++l)
        sym[static_cast<size_t>(p * L + l)] =
            0.5f * (unary[static_cast<size_t>(p * L + l)] + unary[static_cast<size_t>(m * L + l)]);
    }
    unary.swap(sym);
  }
  std::vector<PottsEdge> edges;
  edges.reserve(graph.edges.size());
  const float sig = std::max(1e-6f, options.sdf_sigma);
  const bool normals = samples.N.rows() == n;
  for (const auto& e : graph.edges) {
    const float ds = (r.nsdf[static_cast<size_t>(e.a)] - r.nsdf[static_cast<size_t>(e.b)]) / sig;
    float w = options.smoothness * std::exp(-ds * ds);
    if (normals && options.crease_weight > 0) {
      const float c = std::abs(samples.N.row(e.a).dot(samples.N.row(e.b)));
      w *= (1.0f - options.crease_weight) + options.crease_weight * std::max(0.05f, c);
    }
    edges.push_back({e.a, e.b, w});
  }
  AlphaExpansionOptions ae;
  ae.min_cycle_gain = options.min_cycle_gain;
  ae.max_cycles = options.max_cycles;
  r.level = alpha_expansion(unary, L, edges, {}, {}, ae).labels;
  r.cluster = label_components(graph, r.level, &r.num_clusters);
  return r;
}

}  // namespace inspire
