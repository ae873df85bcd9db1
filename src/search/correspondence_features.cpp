#include "search/correspondence_features.h"

#include <Eigen/Dense>
#include <random>

namespace inspire::correspondence_internal {

PartMap part_map(const LocalSignatures& s, bool spin) {
  PartMap m;
  m.begin = spin ? 0 : s.spin_padded();
  m.end = spin ? s.spin_padded() : s.stride();
  const double W = spin ? s.spin_weight_total() : s.hist_weight_total();
  const double top = spin ? s.spin_weight_top() : s.hist_weight_top();
  m.scale.resize(m.end - m.begin);
  // Values of level l carry weight w_l (0 on padding).
  for (std::size_t k = m.begin; k < m.end; ++k) {
    const std::int16_t w = s.weights()[k];
    m.scale[k - m.begin] = static_cast<float>(std::sqrt(w / W));
  }
  m.top = static_cast<float>(top / W);
  return m;
}

FeatureTable make_feature_table(int order, float period) {
  FeatureTable t;
  t.order = order;
  t.period = period;
  const double L = period, pi = 3.14159265358979323846;
  auto spectrum = [&](double w) { return 2.0 / (pi * (1.0 + 4.0 * w * w)); };
  if (order == 0) return t;
  t.a0 = static_cast<float>(std::sqrt(L * spectrum(0)));
  t.ang.assign(static_cast<size_t>(FeatureTable::kBuckets) * 2 * order, 0.0f);
  for (int b = 0; b < FeatureTable::kBuckets; ++b) {
    // Bucket b holds floats with exponent e = b / 128 and mantissa (b % 128 + [0, 1)) / 128.
    const double c = std::ldexp(1.0 + (b % 128 + 0.5) / 128.0, b / 128);
    const double lx = std::log(c / LocalSignatures::kQuant);
    for (int j = 1; j <= order; ++j) {
      const double a = std::sqrt(2 * L * spectrum(j * L));
      t.ang[static_cast<size_t>(b) * 2 * order + 2 * (j - 1)] = static_cast<float>(a * std::cos(j * L * lx));
      t.ang[static_cast<size_t>(b) * 2 * order + 2 * (j - 1) + 1] = static_cast<float>(a * std::sin(j * L * lx));
    }
  }
  return t;
}

void sparse_feature(const std::uint16_t* row, const PartSpace& ps, std::vector<std::pair<int, float>>& out) {
  out.clear();
  const int w = ps.table->width();
  const std::uint16_t* p = row + ps.map.begin;
  const std::size_t n = ps.map.end - ps.map.begin;
  for (std::size_t k = 0; k < n; ++k) {
    if (p[k] == 0) continue;
    const int a = ps.active[k];
    if (a < 0) continue;
    const float sc = ps.map.scale[k];
    float f[8];
    ps.table->feature(p[k], f);
    for (int t = 0; t < w; ++t) out.emplace_back(a + t, sc * f[t]);
  }
}

Eigen::VectorXf query_mean(const PartSpace& ps, const LocalSignatures& q) {
  std::vector<std::pair<int, float>> sf;
  Eigen::VectorXf mu = Eigen::VectorXf::Zero(std::max(ps.active_dims, 1));
  for (int i = 0; i < q.size(); ++i) {
    sparse_feature(q.row(i), ps, sf);
    for (auto [a, v] : sf) mu[a] += v;
  }
  if (q.size() > 0) mu /= static_cast<float>(q.size());
  return mu;
}

namespace {

// Orthonormal basis of the columns of Y (thin QR).
Eigen::MatrixXf orthonormalize(const Eigen::MatrixXf& Y) {
  Eigen::HouseholderQR<Eigen::MatrixXf> qr(Y);
  return qr.householderQ() * Eigen::MatrixXf::Identity(Y.rows(), Y.cols());
}

// Active dims: the values non-zero in some query sample and of positive weight (others never
// meet a query feature), each table.width() features wide.
void set_active_dims(PartSpace& ps, const LocalSignatures& q, const FeatureTable& table) {
  const std::size_t n = ps.map.end - ps.map.begin;
  const int M = q.size();
  std::vector<char> used(n, 0);
  for (int i = 0; i < M; ++i) {
    const std::uint16_t* p = q.row(i) + ps.map.begin;
    for (std::size_t k = 0; k < n; ++k) used[k] |= (p[k] != 0);
  }
  ps.active.assign(n, -1);
  int D = 0;
  for (std::size_t k = 0; k < n; ++k)
    if (used[k] && ps.map.scale[k] > 0) {
      ps.active[k] = D;
      D += table.width();
    }
  ps.active_dims = D;
  ps.active_bits.assign((n + 31) / 32, 0u);
  for (std::size_t k = 0; k < n; ++k)
    if (ps.active[k] >= 0) ps.active_bits[k / 32] |= 1u << (k % 32);
}

// The query samples that fit the subspace: `fit_samples` of the M picked by `seed`, ascending
// (all when fit_samples <= 0 or >= M).
std::vector<int> fitting_rows(int M, int fit_samples, std::uint64_t seed) {
  std::vector<int> fit(static_cast<size_t>(M));
  for (int i = 0; i < M; ++i) fit[static_cast<size_t>(i)] = i;
  if (fit_samples > 0 && fit_samples < M) {
    std::mt19937_64 rng(seed);
    std::shuffle(fit.begin(), fit.end(), rng);
    fit.resize(static_cast<size_t>(fit_samples));
    std::sort(fit.begin(), fit.end());
  }
  return fit;
}

// The fitting rows' features, sparse (compressed rows) and not centred, with the mean `mu`
// they are centred by in the products: X Y = Xs Y - 1 (mu^T Y) and X^T Z = Xs^T Z - mu (1^T Z).
// Fitting all 3000 query samples took 550 ms per query with a dense centred X, 300 ms so (see
// CorrespondenceIndexOptions::fit_samples).
struct FittingFeatures {
  int rows = 0, dims = 0;  // nf fitting rows, D active dims
  std::vector<int> begin, col;
  std::vector<float> val;
  const Eigen::VectorXf* mu = nullptr;

  using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Eigen::MatrixXf times(const Eigen::MatrixXf& Yc) const {  // X Y
    const RowMat Y = Yc;
    RowMat r = RowMat::Zero(std::max(rows, 1), Y.cols());
    for (int i = 0; i < rows; ++i)
      for (int e = begin[static_cast<size_t>(i)]; e < begin[static_cast<size_t>(i) + 1]; ++e)
        r.row(i) += val[static_cast<size_t>(e)] * Y.row(col[static_cast<size_t>(e)]);
    if (rows > 0) r.rowwise() -= mu->transpose() * Yc;
    return r;
  }
  Eigen::MatrixXf times_t(const Eigen::MatrixXf& Zc) const {  // X^T Z
    const RowMat Z = Zc;
    RowMat r = RowMat::Zero(std::max(dims, 1), Z.cols());
    for (int i = 0; i < rows; ++i)
      for (int e = begin[static_cast<size_t>(i)]; e < begin[static_cast<size_t>(i) + 1]; ++e)
        r.row(col[static_cast<size_t>(e)]) += val[static_cast<size_t>(e)] * Z.row(i);
    if (rows > 0) r -= *mu * Zc.colwise().sum();
    return r;
  }
};

FittingFeatures fitting_features(const PartSpace& ps, const LocalSignatures& q, const std::vector<int>& fit) {
  FittingFeatures x;
  x.rows = static_cast<int>(fit.size());
  x.dims = ps.active_dims;
  x.mu = &ps.mu;
  x.begin.assign(static_cast<size_t>(x.rows) + 1, 0);
  std::vector<std::pair<int, float>> sf;
  for (int r = 0; r < x.rows; ++r) {
    sparse_feature(q.row(fit[static_cast<size_t>(r)]), ps, sf);
    for (auto [a, v] : sf) {
      x.col.push_back(a);
      x.val.push_back(v);
    }
    x.begin[static_cast<size_t>(r) + 1] = static_cast<int>(x.col.size());
  }
  return x;
}

// The d leading principal directions of the centred fitting features, D x d: randomized
// subspace iteration (Halko, Martinsson & Tropp 2011) on C = X^T X.
Eigen::MatrixXf principal_directions(const FittingFeatures& X, int d, std::uint64_t seed) {
  const int D = X.dims;
  const int l = std::min(std::max(D, 1), d + 8);
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ull);
  std::normal_distribution<float> g(0.0f, 1.0f);
  Eigen::MatrixXf Y(std::max(D, 1), l);
  for (int c = 0; c < l; ++c)
    for (int r = 0; r < Y.rows(); ++r) Y(r, c) = g(rng);
  for (int it = 0; it < 3; ++it) {
    Y = orthonormalize(Y);
    Y = X.times_t(X.times(Y));
  }
  const Eigen::MatrixXf Qb = orthonormalize(Y);
  const Eigen::MatrixXf XQ = X.times(Qb);
  const Eigen::MatrixXf B = XQ.transpose() * XQ;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXf> es(B);
  // Eigenvalues ascending: take the last d.
  return Qb * es.eigenvectors().rightCols(d);
}

}  // namespace

PartSpace build_space(const LocalSignatures& q, bool spin, const FeatureTable& table, int want_dims, int fit_samples,
                      std::uint64_t seed, int Mp) {
  PartSpace ps;
  ps.map = part_map(q, spin);
  ps.table = &table;
  set_active_dims(ps, q, table);
  const int M = q.size(), D = ps.active_dims;
  const int d = std::max(1, std::min(want_dims, std::max(1, std::min(D, M))));
  ps.dims = d;
  // The mean over all samples; the subspace from the fitting subset.
  ps.mu = query_mean(ps, q);
  const FittingFeatures X = fitting_features(ps, q, fitting_rows(M, fit_samples, seed));
  ps.U = principal_directions(X, d, seed);
  place_query(ps, q, Mp);
  return ps;
}

void place_query(PartSpace& ps, const LocalSignatures& q, int Mp) {
  const int D = ps.active_dims, d = ps.dims, M = q.size();
  const FeatureTable& table = *ps.table;
  std::vector<std::pair<int, float>> sf;
  ps.Umu = ps.U.transpose() * ps.mu;
  ps.dpad = (d + 1 + 15) / 16 * 16;
  ps.Uext.assign(static_cast<size_t>(std::max(D, 1)) * ps.dpad, 0.0f);
  for (int a = 0; a < D; ++a) {
    for (int k = 0; k < d; ++k) ps.Uext[static_cast<size_t>(a) * ps.dpad + k] = ps.U(a, k);
    ps.Uext[static_cast<size_t>(a) * ps.dpad + d] = ps.mu[a];
  }

  {
    const int W = table.width(), P = (W + 1) / 2, values = D / W;
    ps.Ubf.assign(static_cast<size_t>(std::max(values, 1)) * P * ps.dpad * 2, 0);
    for (int v = 0; v < values; ++v)
      for (int t = 0; t < W; ++t)
        for (int k = 0; k < ps.dpad; ++k)
          ps.Ubf[((static_cast<size_t>(v) * P + t / 2) * ps.dpad + k) * 2 + t % 2] =
              to_bf16(ps.Uext[static_cast<size_t>(v * W + t) * ps.dpad + k]);
  }

  // Query coordinates, (d + 1) x Mp, transposed for the scan kernel.
  ps.coords.assign(static_cast<size_t>(d + 1) * static_cast<size_t>(Mp), 0.0f);
  Eigen::VectorXf c(d);
  for (int j = 0; j < M; ++j) {
    sparse_feature(q.row(j), ps, sf);
    c = -ps.Umu;
    for (auto [a, v] : sf) c += v * ps.U.row(a).transpose();
    for (int k = 0; k < d; ++k) ps.coords[static_cast<size_t>(k) * Mp + static_cast<size_t>(j)] = c[k];
    ps.coords[static_cast<size_t>(d) * Mp + static_cast<size_t>(j)] = 1.0f;
  }
}

void permute_columns(PartSpace& ps, const std::vector<int>& order, int Mp) {
  std::vector<float> c(ps.coords.size(), 0.0f);
  for (int k = 0; k <= ps.dims; ++k)
    for (size_t t = 0; t < order.size(); ++t)
      c[static_cast<size_t>(k) * Mp + t] = ps.coords[static_cast<size_t>(k) * Mp + static_cast<size_t>(order[t])];
  ps.coords.swap(c);
}

}  // namespace inspire::correspondence_internal
