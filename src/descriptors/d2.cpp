#include "descriptors/d2.h"

#include <cmath>
#include <string>
#include <vector>

#include "core/error.h"

namespace inspire {

D2Result compute_d2(const SampleSet& samples, const D2Options& o) {
  const int n = samples.size();
  if (n < 2) throw InputError("D2: need at least 2 samples, got " + std::to_string(n));
  if (!samples.P.allFinite()) throw InputError("D2: sample positions contain NaN or infinity");
  if (o.bins < 2 || o.bins > 4096 || (o.bins & (o.bins - 1)) != 0)
    throw InputError("D2: bins must be a power of two in [2, 4096], got " + std::to_string(o.bins));
  if (o.splat_radius < 0 || o.splat_radius > 8) throw InputError("D2: splat_radius must be in [0, 8]");
  if (o.distance_subbins < 1 || o.distance_subbins > 256) throw InputError("D2: distance_subbins must be in [1, 256]");
  if (!(o.sigma_bins > 0) && !(o.own_bin_mass > 0 && o.own_bin_mass < 1))
    throw InputError("D2: own_bin_mass must be in (0, 1)");
  if (!std::isfinite(o.sigma_bins)) throw InputError("D2: sigma_bins must be finite");
  if (o.max_pairs < 0) throw InputError("D2: max_pairs must be >= 0");
  if (o.max_pairs == 0 && n > 90000)
    throw InputError("D2: " + std::to_string(n) + " samples are too many for all pairs; set max_pairs");
  const double sigma = o.sigma_bins > 0 ? o.sigma_bins : gaussian_sigma_for_own_bin_mass(o.own_bin_mass);

  D2Result r;
  r.max_distance = pair_distance_scale(samples.P, o.distance_normalization, o.fixed_max_distance);
  const int cells = o.bins * o.distance_subbins;
  const std::vector<std::uint64_t> counts =
      pair_distance_counts(samples.P, r.max_distance, cells, o.max_pairs, o.seed, o.parallel, &r.pairs);
  if (r.pairs == 0) throw InputError("D2: no sample pairs were kept; raise max_pairs");

  // Bleeding applied per counting cell (cell centre), deterministic.
  std::vector<double> h(static_cast<std::size_t>(o.bins), 0.0);
  std::vector<double> w(static_cast<std::size_t>(2 * o.splat_radius + 1));
  for (int c = 0; c < cells; ++c) {
    const std::uint64_t k = counts[static_cast<std::size_t>(c)];
    if (k == 0) continue;
    const int first = gaussian_splat((c + 0.5) / o.distance_subbins, sigma, o.splat_radius, o.bins, w.data());
    for (std::size_t t = 0; t < w.size(); ++t)
      if (w[t] != 0) h[static_cast<std::size_t>(first + static_cast<int>(t))] += static_cast<double>(k) * w[t];
  }
  std::vector<float> level0(h.begin(), h.end());
  r.pyramid = make_pyramid(HistogramLayout::kLine, o.bins, std::move(level0));
  return r;
}

Signature d2_signature(const SampleSet& samples, const D2Options& options, const QuantizeOptions& quantize) {
  return Signature::quantize(compute_d2(samples, options).pyramid, quantize);
}

}  // namespace inspire
