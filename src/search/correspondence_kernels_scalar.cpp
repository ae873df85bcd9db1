// The scalar kernels (search/correspondence_kernels.h): the fallback for CPUs without AVX2 and
// for dims above the vector forms' 63, and the reference the tests compare the others with.
#include <algorithm>

#include "search/correspondence_kernels.h"

namespace inspire::correspondence_internal {

void model_coords_scalar(const std::uint16_t* row, const PartSpace& ps, float* out) {
  const int w = ps.table->width(), dp = ps.dpad, d1 = ps.dims + 1;
  std::fill(out, out + d1, 0.0f);
  const std::uint16_t* p = row + ps.map.begin;
  const int n = static_cast<int>(ps.map.end - ps.map.begin);
  for (int k = 0; k < n; ++k) {
    if (p[k] == 0 || ps.active[static_cast<size_t>(k)] < 0) continue;
    const float sc = ps.map.scale[static_cast<size_t>(k)];
    float f[8];
    ps.table->feature(p[k], f);
    const float* u = ps.Uext.data() + static_cast<size_t>(ps.active[static_cast<size_t>(k)]) * dp;
    for (int t = 0; t < w; ++t, u += dp) {
      const float c = sc * f[t];
      for (int j = 0; j < d1; ++j) out[j] += c * u[j];
    }
  }
  out[ps.dims] += ps.map.top;
}

void scan_scalar(const ScanArgs& a) {
  constexpr int R = kScalarScanRows;
  for (int j = 0; j < a.M; ++j)
    for (int r = 0; r < R; ++r) {
      float s = 0, h = 0;
      for (int k = 0; k < a.ds1; ++k) s += a.As[r * a.ds1 + k] * a.CS[static_cast<size_t>(k) * a.Mp + j];
      for (int k = 0; k < a.dh1; ++k) h += a.Ah[r * a.dh1 + k] * a.CH[static_cast<size_t>(k) * a.Mp + j];
      const float v = std::max(s, 0.0f) * std::max(h, 0.0f);
      if (v > a.heaps[r].threshold()) a.heaps[r].push(v, j);
    }
}

}  // namespace inspire::correspondence_internal
