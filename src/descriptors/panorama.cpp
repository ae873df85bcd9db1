#include "descriptors/panorama.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <complex>
#include <cstring>
#include <numbers>
#include <string>

#include "core/error.h"
#include "core/fnv1a.h"

namespace inspire {

namespace {

constexpr std::uint8_t kVersion = 1;

void put_u32(std::vector<std::uint8_t>& b, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) b.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
}

std::uint32_t get_u32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  for (int k = 0; k < 4; ++k) v |= std::uint32_t{p[k]} << (8 * k);
  return v;
}

std::size_t feature_count(const PanoramaOptions& o) {
  return static_cast<std::size_t>(6 * o.angular_coefficients * o.axial_coefficients);
}

// Two unit vectors completing `a` to an orthonormal basis.
void perpendicular_basis(const Vec3& a, Vec3& b1, Vec3& b2) {
  const Vec3 helper = std::abs(a.x()) < 0.9f ? Vec3::UnitX() : Vec3::UnitY();
  b1 = a.cross(helper).normalized();
  b2 = a.cross(b1).normalized();
}

}  // namespace

void check_panorama_options(const PanoramaOptions& o) {
  auto fail = [](const std::string& m) { throw InputError("panorama: " + m); };
  if (o.angles < 8 || o.angles > 1024) fail("angles must be in [8, 1024], got " + std::to_string(o.angles));
  if (o.heights < 4 || o.heights > 1024) fail("heights must be in [4, 1024], got " + std::to_string(o.heights));
  if (o.supersampling < 1 || o.supersampling > 8) fail("supersampling must be in [1, 8], got " + std::to_string(o.supersampling));
  if (o.angular_coefficients < 1 || o.angular_coefficients > o.angles / 2)
    fail("angular_coefficients must be in [1, angles / 2], got " + std::to_string(o.angular_coefficients));
  if (o.axial_coefficients < 1 || o.axial_coefficients > o.heights / 2)
    fail("axial_coefficients must be in [1, heights / 2], got " + std::to_string(o.axial_coefficients));
  if (!(o.extent > 0) || !std::isfinite(o.extent)) fail("extent must be a finite number > 0");
  if (!(o.power > 0 && o.power <= 1)) fail("power must be in (0, 1]");
}

std::vector<float> panorama_maps(const RayScene& scene, const PrincipalFrame& frame, const PanoramaOptions& o, bool parallel) {
  check_panorama_options(o);
  if (!(frame.mean_distance > 0)) throw InputError("panorama: the shape has no extent (all samples at one point)");
  const float R = o.extent * frame.mean_distance;
  const int A = o.angles, H = o.heights;
  const std::size_t map_size = static_cast<std::size_t>(A) * static_cast<std::size_t>(H);
  std::vector<float> maps(6 * map_size, 0.0f);
  const int S = o.supersampling, AS = A * S;
  const float weight = 1.0f / static_cast<float>(S * S);
  auto row = [&](int job) {
    const int axis = job / H, j = job % H;
    const Vec3 a = frame.axes.col(axis);
    Vec3 b1, b2;
    perpendicular_basis(a, b1, b2);
    std::vector<Ray> rays(static_cast<std::size_t>(AS));
    std::vector<RayHit> hits(static_cast<std::size_t>(AS));
    float* sdm = maps.data() + static_cast<std::size_t>(2 * axis) * map_size + static_cast<std::size_t>(j) * A;
    float* ndm = sdm + map_size;
    for (int sub = 0; sub < S; ++sub) {
      const float height = -R + (static_cast<float>(j * S + sub) + 0.5f) * 2.0f * R / static_cast<float>(H * S);
      for (int i = 0; i < AS; ++i) {
        const float theta = 2.0f * std::numbers::pi_v<float> * (static_cast<float>(i) + 0.5f) / static_cast<float>(AS);
        const Vec3 out = std::cos(theta) * b1 + std::sin(theta) * b2;
        Ray& r = rays[static_cast<std::size_t>(i)];
        r.origin = frame.centre + height * a + R * out;
        r.dir = -out;
        r.tnear = 0;
        r.tfar = R;
      }
      scene.intersect(rays, hits);
      for (int i = 0; i < AS; ++i) {
        const RayHit& h = hits[static_cast<std::size_t>(i)];
        if (!h.hit()) continue;
        sdm[i / S] += weight * std::clamp((R - h.t) / R, 0.0f, 1.0f);
        ndm[i / S] += weight * std::min(1.0f, std::abs(h.normal.dot(rays[static_cast<std::size_t>(i)].dir)));
      }
    }
  };
  if (parallel) {
    tbb::parallel_for(0, 3 * H, row);
  } else {
    for (int job = 0; job < 3 * H; ++job) row(job);
  }
  return maps;
}

std::vector<float> panorama_features(const std::vector<float>& maps, const PanoramaOptions& o) {
  check_panorama_options(o);
  const int A = o.angles, H = o.heights, KU = o.angular_coefficients, KV = o.axial_coefficients;
  const std::size_t map_size = static_cast<std::size_t>(A) * static_cast<std::size_t>(H);
  if (maps.size() != 6 * map_size)
    throw InputError("panorama: " + std::to_string(maps.size()) + " map values, expected " + std::to_string(6 * map_size));
  using C = std::complex<double>;
  const double two_pi = 2.0 * std::numbers::pi;
  std::vector<C> tw_u(static_cast<std::size_t>(A)), tw_v(static_cast<std::size_t>(H));
  for (int i = 0; i < A; ++i) tw_u[static_cast<std::size_t>(i)] = std::polar(1.0, -two_pi * i / A);
  for (int j = 0; j < H; ++j) tw_v[static_cast<std::size_t>(j)] = std::polar(1.0, -two_pi * j / H);
  std::vector<float> out(feature_count(o));
  std::vector<C> rows(static_cast<std::size_t>(H * KU));
  for (int m = 0; m < 6; ++m) {
    const float* x = maps.data() + static_cast<std::size_t>(m) * map_size;
    // Along the angle: G[j][ku] for ku < KU.
    for (int j = 0; j < H; ++j)
      for (int ku = 0; ku < KU; ++ku) {
        C s = 0;
        for (int i = 0; i < A; ++i) s += static_cast<double>(x[j * A + i]) * tw_u[static_cast<std::size_t>((ku * i) % A)];
        rows[static_cast<std::size_t>(j * KU + ku)] = s;
      }
    // Along the height, both signs of kv; the flip-invariant mean of the two magnitudes.
    for (int ku = 0; ku < KU; ++ku)
      for (int kv = 0; kv < KV; ++kv) {
        C plus = 0, minus = 0;
        for (int j = 0; j < H; ++j) {
          const C g = rows[static_cast<std::size_t>(j * KU + ku)];
          plus += g * tw_v[static_cast<std::size_t>((kv * j) % H)];
          minus += g * std::conj(tw_v[static_cast<std::size_t>((kv * j) % H)]);
        }
        const double mag = 0.5 * (std::abs(plus) + std::abs(minus)) / static_cast<double>(map_size);
        out[static_cast<std::size_t>((m * KU + ku) * KV + kv)] = static_cast<float>(std::pow(mag, static_cast<double>(o.power)));
      }
  }
  return out;
}

Panorama compute_panorama(const RayScene& scene, const SampleSet& samples, const PanoramaOptions& o, bool parallel) {
  Panorama p;
  p.options = o;
  p.features = panorama_features(panorama_maps(scene, principal_frame(samples.P), o, parallel), o);
  return p;
}

bool Panorama::compatible(const Panorama& b) const {
  const PanoramaOptions& x = options;
  const PanoramaOptions& y = b.options;
  return x.angles == y.angles && x.heights == y.heights && x.supersampling == y.supersampling &&
         x.angular_coefficients == y.angular_coefficients &&
         x.axial_coefficients == y.axial_coefficients && x.extent == y.extent && x.power == y.power &&
         features.size() == b.features.size();
}

float panorama_distance(const Panorama& a, const Panorama& b) {
  if (!a.compatible(b)) throw InputError("panorama: the two panoramas were made with other options");
  float d = 0;
  for (std::size_t k = 0; k < a.features.size(); ++k) d += std::abs(a.features[k] - b.features[k]);
  return d;
}

int PanoramaIndex::add(const Panorama& p) {
  if (p.empty()) throw InputError("panorama index: an empty panorama");
  if (count_ == 0) {
    first_ = p;
  } else if (!first_.compatible(p)) {
    throw InputError("panorama index: a panorama made with other options than the first");
  }
  values_.insert(values_.end(), p.features.begin(), p.features.end());
  return count_++;
}

void PanoramaIndex::scan(const Panorama& q, float distance_scale, float* out) const {
  if (count_ == 0) return;
  if (!first_.compatible(q)) throw InputError("panorama index: the query was made with other options");
  if (!(distance_scale > 0)) throw InputError("panorama index: distance_scale must be > 0");
  const std::size_t dim = q.features.size();
  const float inv_scale = 1.0f / distance_scale;
  const float* x = q.features.data();
  for (int i = 0; i < count_; ++i) {
    const float* y = values_.data() + static_cast<std::size_t>(i) * dim;
    float d = 0;
    for (std::size_t k = 0; k < dim; ++k) d += std::abs(x[k] - y[k]);
    out[i] = std::exp(-d * inv_scale);
  }
}

std::vector<float> PanoramaIndex::scan(const Panorama& q, float distance_scale) const {
  std::vector<float> out(static_cast<std::size_t>(count_));
  scan(q, distance_scale, out.data());
  return out;
}

std::vector<std::uint8_t> Panorama::to_bytes() const {
  std::vector<std::uint8_t> b = {'I', 'P', 'N', kVersion};
  for (int v : {options.angles, options.heights, options.supersampling, options.angular_coefficients, options.axial_coefficients})
    put_u32(b, static_cast<std::uint32_t>(v));
  for (float v : {options.extent, options.power}) put_u32(b, std::bit_cast<std::uint32_t>(v));
  put_u32(b, static_cast<std::uint32_t>(features.size()));
  for (float v : features) put_u32(b, std::bit_cast<std::uint32_t>(v));
  const std::uint64_t h = fnv1a64(b.data(), b.size());
  put_u32(b, static_cast<std::uint32_t>(h));
  put_u32(b, static_cast<std::uint32_t>(h >> 32));
  return b;
}

Panorama Panorama::from_bytes(const std::uint8_t* data, std::size_t size) {
  constexpr std::size_t kHeader = 4 + 7 * 4 + 4;
  if (size < kHeader + 8) throw InputError("panorama blob: truncated (" + std::to_string(size) + " bytes)");
  if (std::memcmp(data, "IPN", 3) != 0) throw InputError("panorama blob: not a panorama (bad magic)");
  if (data[3] != kVersion)
    throw InputError("panorama blob: version " + std::to_string(data[3]) + " (this build reads " + std::to_string(kVersion) + ")");
  const std::uint64_t stored = std::uint64_t{get_u32(data + size - 8)} | (std::uint64_t{get_u32(data + size - 4)} << 32);
  if (fnv1a64(data, size - 8) != stored) throw InputError("panorama blob: checksum mismatch (corrupted)");
  Panorama p;
  const std::uint8_t* q = data + 4;
  int* ints[] = {&p.options.angles, &p.options.heights, &p.options.supersampling, &p.options.angular_coefficients,
                 &p.options.axial_coefficients};
  for (int* v : ints) {
    *v = static_cast<int>(get_u32(q));
    q += 4;
  }
  float* floats[] = {&p.options.extent, &p.options.power};
  for (float* v : floats) {
    *v = std::bit_cast<float>(get_u32(q));
    q += 4;
  }
  try {
    check_panorama_options(p.options);
  } catch (const InputError& e) {
    throw InputError(std::string("panorama blob: ") + e.what());
  }
  const std::size_t n = get_u32(q);
  q += 4;
  if (n != feature_count(p.options) || size != kHeader + 4 * n + 8)
    throw InputError("panorama blob: " + std::to_string(n) + " features do not fit its options or size");
  p.features.resize(n);
  for (std::size_t k = 0; k < n; ++k, q += 4) {
    p.features[k] = std::bit_cast<float>(get_u32(q));
    if (!std::isfinite(p.features[k]) || p.features[k] < 0) throw InputError("panorama blob: a feature is not a finite magnitude");
  }
  return p;
}

}  // namespace inspire
