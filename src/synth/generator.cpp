#include "synth/generator.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <system_error>

#include "core/error.h"
#include "synth/off_writer.h"
#include "synth/primitives.h"

namespace inspire {
namespace {

using synth::Affine;
using synth::Vec2;

constexpr float kPi = std::numbers::pi_v<float>;
float rad(float degrees) { return degrees * kPi / 180.0f; }
float lerp(float a, float b, float t) { return a + (b - a) * t; }
float smooth(float t) { return t * t * (3.0f - 2.0f * t); }

// ---------------------------------------------------------------------------------------------
// Deterministic RNG (SplitMix64): the standard library's distributions are not specified
// bit-for-bit, so the generator does its own mapping to floats.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double unit() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  float uni(float a, float b) { return a + (b - a) * static_cast<float>(unit()); }
  bool chance(double p) { return unit() < p; }
  int integer(int lo, int hi) { return lo + static_cast<int>(next() % static_cast<std::uint64_t>(hi - lo + 1)); }
  // Index drawn with probability proportional to weights[i].
  int pick(std::initializer_list<double> weights) {
    double total = 0.0;
    for (double w : weights) total += w;
    double x = unit() * total;
    int i = 0;
    for (double w : weights) {
      if (x < w) return i;
      x -= w;
      ++i;
    }
    return i - 1;
  }

 private:
  std::uint64_t state_;
};

std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::uint64_t model_seed(std::uint64_t seed, const std::string& class_name, int index) {
  std::uint64_t h = 0xcbf29ce484222325ull;  // FNV-1a of the class name
  for (unsigned char c : class_name) h = (h ^ c) * 0x100000001b3ull;
  return mix(mix(seed) ^ mix(h) ^ mix(static_cast<std::uint64_t>(index) + 1));
}

// ---------------------------------------------------------------------------------------------
// Model assembly.

struct Model {
  Mesh mesh;
  std::vector<std::string> labels;

  void add(const std::string& label, const std::string& instance, const Mesh& part) {
    Mesh p = part;
    p.nodes = {instance};
    p.face_node.assign(static_cast<size_t>(p.F.rows()), 0);
    synth::append(mesh, p);
    labels.insert(labels.end(), static_cast<size_t>(p.F.rows()), label);
  }
  // `part` is built on the +x side (the object's left when it faces +z); adds it and its
  // mirror image across x = 0.
  void add_pair(const std::string& label, const std::string& instance, const Mesh& part) {
    add(label, instance + "_left", part);
    add(label, instance + "_right", synth::mirrored_x(part));
  }
};

Affine T(const Vec3& t) { return Affine::translation(t); }
Affine T(float x, float y, float z) { return Affine::translation(Vec3(x, y, z)); }
Affine Rx(float degrees) { return Affine::rotation(Vec3::UnitX(), rad(degrees)); }
Affine Ry(float degrees) { return Affine::rotation(Vec3::UnitY(), rad(degrees)); }
Affine Rz(float degrees) { return Affine::rotation(Vec3::UnitZ(), rad(degrees)); }
Mesh xf(const Mesh& m, const Affine& a) { return synth::transformed(m, a); }

// Orientation-preserving vertex deformation (the caller guarantees a positive Jacobian).
template <typename F>
Mesh deformed(Mesh m, F f) {
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) m.V.row(i) = f(Vec3(m.V.row(i).transpose())).transpose();
  return m;
}

// A lifting surface: root section at x = 0 with its leading edge at the origin, chord along
// -z, thickness along y, span along +x. Sweep is of the leading edge.
struct WingSpec {
  float span = 1.0f;
  float root_chord = 1.0f;
  float tip_chord = 0.5f;
  float sweep_deg = 0.0f;
  float dihedral_deg = 0.0f;
  float thickness = 0.12f;
  int airfoil_points = 32;
};

Mesh make_wing(const WingSpec& w) {
  const auto foil = synth::airfoil_section(w.thickness, w.airfoil_points);
  // Sections about 0.22 local chords apart (denser towards a tapered tip), so the quads next
  // to the finely spaced leading edge stay reasonably shaped.
  const int fine = 512;
  std::vector<double> cumulative(fine + 1, 0.0);
  for (int i = 0; i < fine; ++i) {
    const float u = (static_cast<float>(i) + 0.5f) / fine;
    cumulative[static_cast<size_t>(i) + 1] =
        cumulative[static_cast<size_t>(i)] + w.span / fine / (0.22f * lerp(w.root_chord, w.tip_chord, u));
  }
  const int sections = std::clamp(static_cast<int>(std::lround(cumulative.back())), 3, 40);
  std::vector<std::vector<Vec3>> rings;
  for (int k = 0, i = 0; k <= sections; ++k) {
    const double target = cumulative.back() * k / sections;
    while (i < fine && cumulative[static_cast<size_t>(i) + 1] < target) ++i;
    const double seg = cumulative[static_cast<size_t>(i) + 1] - cumulative[static_cast<size_t>(i)];
    const float u = k == sections ? 1.0f
                                  : static_cast<float>((i + (seg > 0 ? (target - cumulative[static_cast<size_t>(i)]) / seg : 0.0)) / fine);
    const float x = u * w.span, zle = -x * std::tan(rad(w.sweep_deg)), y = x * std::tan(rad(w.dihedral_deg));
    const float c = lerp(w.root_chord, w.tip_chord, u);
    std::vector<Vec3> ring;
    for (const auto& p : foil) ring.emplace_back(x, y + p.y() * c, zle - p.x() * c);
    rings.push_back(std::move(ring));
  }
  return synth::make_loft(rings, synth::LoftCaps::kStrip);
}

// Same wing standing up: span along +y, thickness along x.
Mesh make_fin(const WingSpec& w) { return xf(make_wing(w), Rz(90.0f)); }

// Cubic Bezier sampled so consecutive rings are about `spacing` apart.
std::vector<Vec3> curve(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3, float spacing) {
  const float len = 0.5f * ((p1 - p0).norm() + (p2 - p1).norm() + (p3 - p2).norm() + (p3 - p0).norm());
  const int n = std::clamp(static_cast<int>(std::ceil(len / spacing)) + 1, 3, 96);
  return synth::bezier(p0, p1, p2, p3, n);
}
std::vector<Vec3> line(const Vec3& a, const Vec3& b, float spacing) {
  return curve(a, a + (b - a) / 3.0f, a + 2.0f * (b - a) / 3.0f, b, spacing);
}
// Radii from r0 to r1 along n points, eased by exponent `power`.
std::vector<float> taper(size_t n, float r0, float r1, float power = 1.0f) {
  std::vector<float> r(n);
  for (size_t i = 0; i < n; ++i) r[i] = lerp(r0, r1, std::pow(static_cast<float>(i) / static_cast<float>(n - 1), power));
  return r;
}
Mesh tube(const std::vector<Vec3>& path, const std::vector<float>& radii, int segments, bool round_caps,
          float aspect = 1.0f, const Vec3& up = Vec3::UnitX()) {
  synth::TubeOptions o;
  o.segments = segments;
  o.round_caps = round_caps;
  o.aspect = aspect;
  o.up = up;
  return synth::make_tube(path, radii, o);
}
// Ring spacing that makes roughly square quads on a tube of radius r with `segments` sides.
float spacing_for(float r, int segments) { return 2.0f * kPi * r / static_cast<float>(segments) * 1.5f; }

// Thin-walled frustum shell (lamp shade): a closed-loop lathe of a thin quad, axis +y, open
// at both ends, bottom radius rb at y = 0, top radius rt at y = h, wall thickness t.
Mesh make_shell(float rb, float rt, float h, float t, int segments) {
  return synth::make_lathe({Vec2(rb, 0), Vec2(rt, h), Vec2(rt - t, h), Vec2(rb - t, 0)}, segments, true);
}

// ---------------------------------------------------------------------------------------------
// Airplane: body, wing, stabilizer, rudder, engine.
//
// The build_* recipes (airplane, spaceship, fourleg, chair) are long by design: each reads as
// the model's parts in order, every part a few primitives with random proportions, and the random
// draws must stay in exactly this order (the embedded default library and the tests' fixtures are
// these models, bit for bit). Splitting them per part would scatter one shape's proportions
// (shared by several parts) over many functions.

void build_airplane(Rng& rng, Model& m) {
  const float L = rng.uni(9.0f, 14.0f);
  const float R = L * rng.uni(0.045f, 0.07f);
  const float hr = rng.uni(1.0f, 1.15f);
  const float nose = rng.uni(0.1f, 0.18f), tailf = rng.uni(0.25f, 0.35f);
  const float tail_rise = R * rng.uni(0.3f, 0.7f), tail_r = R * rng.uni(0.12f, 0.25f);
  auto fr = [&](float u) {
    if (u > 1 - nose) {
      const float t = (u - (1 - nose)) / nose;
      return R * std::max(std::sqrt(std::max(0.0f, 1 - t * t)), 0.04f);
    }
    if (u < tailf) return R - (R - tail_r) * std::pow(1 - u / tailf, 1.5f);
    return R;
  };
  auto fy = [&](float u) {
    if (u > 1 - nose) {
      const float t = (u - (1 - nose)) / nose;
      return -0.12f * R * t * t;
    }
    if (u < tailf) return tail_rise * std::pow(1 - u / tailf, 1.5f);
    return 0.0f;
  };
  auto u_of = [&](float z) { return std::clamp((z + L / 2) / L, 0.0f, 1.0f); };
  {
    const int n = 46, segs = 28;
    std::vector<std::vector<Vec3>> rings;
    for (int k = 0; k < n; ++k) {
      const float u = 0.5f - 0.5f * std::cos(kPi * static_cast<float>(k) / static_cast<float>(n - 1));
      const float r = fr(u), y = fy(u), z = -L / 2 + L * u;
      std::vector<Vec3> ring;
      for (int j = 0; j < segs; ++j) {
        const float th = 2 * kPi * static_cast<float>(j) / segs;
        ring.emplace_back(r * std::cos(th), y + hr * r * std::sin(th), z);
      }
      rings.push_back(std::move(ring));
    }
    m.add("body", "fuselage", synth::make_loft(rings));
  }

  // Main wings.
  const bool delta = rng.chance(0.18);
  WingSpec w;
  float wz;
  if (delta) {
    w.span = L * rng.uni(0.24f, 0.32f);
    w.root_chord = L * rng.uni(0.38f, 0.48f);
    w.tip_chord = w.root_chord * rng.uni(0.08f, 0.15f);
    w.sweep_deg = std::atan((w.root_chord - w.tip_chord) / w.span) * 180.0f / kPi * rng.uni(0.9f, 1.0f);
    w.dihedral_deg = rng.uni(-3.0f, 0.0f);
    w.thickness = rng.uni(0.05f, 0.07f);
    wz = L * rng.uni(0.05f, 0.12f);
  } else {
    w.span = L * rng.uni(0.4f, 0.58f);
    w.root_chord = L * rng.uni(0.13f, 0.2f);
    w.tip_chord = w.root_chord * rng.uni(0.25f, 0.5f);
    w.sweep_deg = rng.uni(0.0f, 35.0f);
    w.dihedral_deg = rng.uni(0.0f, 6.0f);
    w.thickness = rng.uni(0.1f, 0.15f);
    wz = L * rng.uni(0.02f, 0.14f);
  }
  const int mount = delta ? rng.pick({1, 1, 0}) : rng.pick({1, 1, 1});  // low, mid, high
  const float wy = mount == 0 ? -0.55f * R : (mount == 1 ? 0.0f : 0.6f * R);
  if (mount == 2) w.dihedral_deg = rng.uni(-3.0f, 1.0f);
  m.add_pair("wing", "wing", xf(make_wing(w), T(0, wy, wz)));

  // Vertical tail (rudder) and horizontal tail (stabilizer), optionally a T-tail.
  WingSpec rw;
  rw.root_chord = L * rng.uni(0.1f, 0.16f);
  rw.tip_chord = rw.root_chord * rng.uni(0.4f, 0.7f);
  rw.span = L * rng.uni(0.1f, 0.17f);
  rw.sweep_deg = rng.uni(30.0f, 50.0f);
  rw.thickness = rng.uni(0.09f, 0.13f);
  const float rz = -L / 2 + rw.root_chord * rng.uni(1.02f, 1.15f);
  const float ru = u_of(rz - rw.root_chord / 2);
  const float ry = fy(ru) + 0.3f * fr(ru);
  m.add("rudder", "rudder", xf(make_fin(rw), T(0, ry, rz)));

  const bool t_tail = !delta && rng.chance(0.22);
  WingSpec sw;
  sw.span = w.span * (delta ? rng.uni(0.4f, 0.55f) : rng.uni(0.3f, 0.42f));
  sw.sweep_deg = std::min(w.sweep_deg + rng.uni(0.0f, 10.0f), 45.0f);
  sw.dihedral_deg = rng.uni(0.0f, 8.0f);
  sw.thickness = rng.uni(0.09f, 0.12f);
  float sy, sz;
  if (t_tail) {
    const float f = 0.93f;
    sw.root_chord = lerp(rw.root_chord, rw.tip_chord, f) * rng.uni(0.9f, 1.1f);
    sz = rz - f * rw.span * std::tan(rad(rw.sweep_deg));
    sy = ry + f * rw.span;
    sw.dihedral_deg = rng.uni(-2.0f, 2.0f);
  } else {
    sw.root_chord = rw.root_chord * rng.uni(0.7f, 1.0f);
    sz = -L / 2 + sw.root_chord * rng.uni(1.05f, 1.3f);
    sy = fy(u_of(sz - sw.root_chord / 2)) + rng.uni(-0.1f, 0.2f) * R;
  }
  sw.tip_chord = sw.root_chord * rng.uni(0.4f, 0.6f);
  m.add_pair("stabilizer", "stabilizer", xf(make_wing(sw), T(0, sy, sz)));

  // Engines: none, two or four under the wings, or a pair on the rear fuselage.
  int engines = delta ? (rng.chance(0.5) ? 0 : 2) : rng.pick({1, 2, 1}) * 2;  // 0, 2 or 4
  if (engines == 4 && rng.chance(0.2)) engines = 2;
  if (engines == 0) return;
  const bool rear = engines == 2 && (delta || rng.chance(0.3));
  const float Ln = rear ? L * rng.uni(0.1f, 0.14f) : w.root_chord * rng.uni(0.6f, 0.9f);
  const float Rn = std::min(Ln * rng.uni(0.18f, 0.26f), rear ? 0.5f * R : 10.0f);
  const std::vector<Vec2> profile = {
      {0.0f, 0.14f * Ln}, {0.55f * Rn, 0.1f * Ln}, {0.8f * Rn, 0.0f},       {0.95f * Rn, 0.03f * Ln},
      {Rn, 0.12f * Ln},   {Rn, 0.55f * Ln},        {0.85f * Rn, 0.85f * Ln}, {0.6f * Rn, Ln},
      {0.35f * Rn, Ln},   {0.0f, 0.93f * Ln}};
  const Mesh nacelle = xf(synth::make_lathe(profile, 24), Rx(-90.0f));  // front at z = 0, back at -Ln
  auto engine_at = [&](const std::string& name, float u) {
    const float xe = u * w.span;
    const float zle = wz - xe * std::tan(rad(w.sweep_deg));
    const float yw = wy + xe * std::tan(rad(w.dihedral_deg));
    const float c = lerp(w.root_chord, w.tip_chord, u);
    const float yn = yw - w.thickness * c * 0.5f - Rn * rng.uni(1.1f, 1.4f);
    const float zn = zle + Ln * rng.uni(0.35f, 0.55f);
    Mesh e = xf(nacelle, T(xe, yn, zn));
    WingSpec pw;
    pw.span = (yw - yn) + 0.1f * w.thickness * c;
    pw.root_chord = Ln * 0.55f;
    pw.tip_chord = Ln * 0.5f;
    pw.thickness = 0.14f;
    pw.airfoil_points = 20;
    synth::append(e, xf(make_fin(pw), T(xe, yn, zn - 0.15f * Ln)));
    m.add_pair("engine", name, e);
  };
  if (rear) {
    const float zn = -L / 2 + L * rng.uni(0.3f, 0.4f);
    const float u = u_of(zn - Ln / 2);
    const float xe = fr(u) * 0.9f + Rn * 1.2f, yn = fy(u) + 0.25f * fr(u);
    Mesh e = xf(nacelle, T(xe, yn, zn));
    WingSpec pw;
    pw.span = xe;
    pw.root_chord = Ln * 0.5f;
    pw.tip_chord = Ln * 0.45f;
    pw.thickness = 0.14f;
    pw.airfoil_points = 20;
    synth::append(e, xf(make_wing(pw), T(0, yn, zn - 0.2f * Ln)));
    m.add_pair("engine", "engine", e);
  } else if (engines == 2) {
    engine_at("engine", rng.uni(0.28f, 0.38f));
  } else {
    engine_at("engine_inner", rng.uni(0.24f, 0.3f));
    engine_at("engine_outer", rng.uni(0.5f, 0.62f));
  }
}

// ---------------------------------------------------------------------------------------------
// Spaceship: hull, fin, thruster, cockpit, antenna.

void build_spaceship(Rng& rng, Model& m) {
  const float L = rng.uni(6.0f, 14.0f);
  const float W = L * rng.uni(0.14f, 0.3f);  // half width
  const float H = W * rng.uni(0.45f, 0.9f);  // half height
  const float p = rng.uni(2.0f, 4.5f);       // cross-section superellipse exponent
  const float uw = rng.uni(0.25f, 0.5f), rear_taper = rng.uni(0.0f, 0.35f), ns = rng.uni(1.3f, 2.5f);
  const float hg = rng.uni(0.6f, 1.0f);
  auto f = [&](float u) {
    if (u < uw) return 1.0f - rear_taper * std::pow((uw - u) / uw, 2.0f);
    const float t = (u - uw) / (1.0f - uw);
    return std::max(std::pow(std::max(0.0f, 1.0f - std::pow(t, ns)), 1.0f / ns), 0.04f);
  };
  auto g = [&](float u) { return std::pow(f(u), hg); };
  {
    const int n = 40, segs = 32;
    std::vector<std::vector<Vec3>> rings;
    for (int k = 0; k < n; ++k) {
      const float u = 0.5f - 0.5f * std::cos(kPi * static_cast<float>(k) / static_cast<float>(n - 1));
      std::vector<Vec3> ring;
      for (int j = 0; j < segs; ++j) {
        const float th = 2 * kPi * static_cast<float>(j) / segs, c = std::cos(th), s = std::sin(th);
        const float x = W * f(u) * std::copysign(std::pow(std::abs(c), 2.0f / p), c);
        const float y = H * g(u) * std::copysign(std::pow(std::abs(s), 2.0f / p), s);
        ring.emplace_back(x, y, -L / 2 + L * u);
      }
      rings.push_back(std::move(ring));
    }
    m.add("hull", "hull", synth::make_loft(rings));
  }
  if (rng.chance(0.3)) {  // side pods on struts
    const float rp = W * rng.uni(0.22f, 0.35f), lp = L * rng.uni(0.3f, 0.45f);
    const float xp = W * rng.uni(0.95f, 1.2f) + rp, yp = -H * rng.uni(0.0f, 0.4f), zp = -L * rng.uni(0.05f, 0.25f);
    Mesh pod = xf(synth::make_capsule(rp, lp, 24), Rx(90.0f) * T(0, -lp / 2, 0));
    pod = xf(pod, T(xp, yp, zp));
    synth::append(pod, xf(synth::make_box(Vec3(xp, rp * 0.35f, lp * 0.4f), rp * 0.3f), T(xp / 2, yp, zp)));
    m.add_pair("hull", "pod", pod);
  }

  // Fins: 2 (side), 3 (top + two low) or 4 (X), swept and thin.
  WingSpec fw;
  fw.span = W * rng.uni(0.9f, 2.0f);
  fw.root_chord = L * rng.uni(0.2f, 0.35f);
  fw.tip_chord = fw.root_chord * rng.uni(0.15f, 0.45f);
  fw.sweep_deg = rng.uni(30.0f, 60.0f);
  fw.thickness = rng.uni(0.05f, 0.09f);
  fw.airfoil_points = 24;
  const float fz = -L / 2 + fw.root_chord + L * rng.uni(0.02f, 0.12f);
  const float fu = std::clamp((fz - 0.5f * fw.root_chord + L / 2) / L, 0.0f, 1.0f);
  const float span_out = fw.span;
  // The root sits inside the hull at 60% of the hull's radius in the fin's direction; the
  // fin reaches span_out beyond the hull surface.
  auto fin_at = [&](float degrees) {
    const float c = std::abs(std::cos(rad(degrees))), s = std::abs(std::sin(rad(degrees)));
    const float r = 1.0f / std::pow(std::pow(c / (W * f(fu)), p) + std::pow(s / (H * g(fu)), p), 1.0f / p);
    WingSpec spec = fw;
    spec.span = 0.4f * r + span_out;
    return xf(make_wing(spec), T(0, 0, fz) * Rz(degrees) * T(0.6f * r, 0, 0));
  };
  switch (rng.pick({1, 1, 1})) {
    case 0:
      m.add_pair("fin", "fin", fin_at(rng.uni(-10.0f, 15.0f)));
      break;
    case 1:
      m.add("fin", "fin_top", fin_at(90.0f));
      m.add_pair("fin", "fin_low", fin_at(-30.0f));
      break;
    default:
      m.add_pair("fin", "fin_up", fin_at(45.0f));
      m.add_pair("fin", "fin_down", fin_at(-45.0f));
  }

  // Thrusters: bell nozzles at the stern, pointing -z.
  const int nt = rng.integer(1, 4);
  const float f0 = f(0.0f), g0 = g(0.0f);
  const float rt = std::min(W * f0, H * g0) * rng.uni(0.55f, 0.8f) / (nt > 1 ? 1.5f : 1.0f);
  const float lt = rt * rng.uni(1.6f, 2.8f);
  const Mesh bell = xf(synth::make_lathe({{0, 0},
                                          {0.7f * rt, 0},
                                          {0.7f * rt, 0.35f * lt},
                                          {0.88f * rt, 0.7f * lt},
                                          {rt, lt},
                                          {0.85f * rt, lt},
                                          {0.45f * rt, 0.5f * lt},
                                          {0, 0.42f * lt}},
                                         20),
                       Rx(-90.0f));
  const float tz = -L / 2 + 0.3f * lt;
  const float dx = W * f0 * 0.5f, dy = H * g0 * 0.4f;
  auto thruster = [&](float x, float y) { return xf(bell, T(x, y, tz)); };
  switch (nt) {
    case 1: m.add("thruster", "thruster", thruster(0, 0)); break;
    case 2: m.add_pair("thruster", "thruster", thruster(dx, 0)); break;
    case 3:
      m.add("thruster", "thruster_top", thruster(0, dy));
      m.add_pair("thruster", "thruster_low", thruster(dx, -dy));
      break;
    default:
      m.add_pair("thruster", "thruster_top", thruster(dx, dy));
      m.add_pair("thruster", "thruster_low", thruster(dx, -dy));
  }

  if (rng.chance(0.85)) {  // cockpit dome on the upper front
    const float cz = L * rng.uni(0.05f, 0.25f), u = (cz + L / 2) / L;
    // One draw per statement: argument evaluation order is unspecified in C++.
    const float rx = W * f(u) * rng.uni(0.3f, 0.5f), ry = H * rng.uni(0.35f, 0.6f), rz = L * rng.uni(0.1f, 0.18f);
    const Vec3 radii(rx, ry, rz);
    m.add("cockpit", "cockpit", xf(synth::make_ellipsoid(radii, 3), T(0, H * g(u) * 0.75f, cz)));
  }
  if (rng.chance(0.6)) {  // antennas: a mast with a ball tip, one on the spine or a pair
    const float r = L * rng.uni(0.005f, 0.009f), len = L * rng.uni(0.08f, 0.2f);
    const float az = -L * rng.uni(0.0f, 0.3f), u = (az + L / 2) / L;
    const bool pair = rng.chance(0.4);
    const float ax = pair ? W * f(u) * 0.5f : 0.0f;
    const float ay = H * g(u) * (pair ? 0.8f : 0.9f);
    const Vec3 base(ax, ay, az), tip = base + len * Vec3(pair ? 0.25f : 0.0f, 1.0f, -0.35f).normalized();
    const auto pts = line(base, tip, len / 6);
    Mesh a = tube(pts, std::vector<float>(pts.size(), r), 12, false);
    synth::append(a, xf(synth::make_ellipsoid(Vec3::Constant(r * 2.5f), 2), T(tip)));
    if (pair)
      m.add_pair("antenna", "antenna", a);
    else
      m.add("antenna", "antenna", a);
  }
}

// ---------------------------------------------------------------------------------------------
// FourLeg: torso, head, neck, leg, tail, earhorn.

void build_fourleg(Rng& rng, Model& m) {
  const float Lt = rng.uni(1.0f, 1.8f);
  const float Rb = Lt * rng.uni(0.17f, 0.27f);
  const float aspect = rng.uni(1.0f, 1.3f);
  const float Ll = 2.0f * Rb * rng.uni(0.7f, 2.0f);
  const float yc = Ll + Rb * 0.6f;
  const float arch = Rb * rng.uni(-0.1f, 0.2f);
  const float r_rear = Rb * rng.uni(0.75f, 0.95f), r_front = Rb * rng.uni(0.85f, 1.05f);
  {
    const int n = 16;
    std::vector<Vec3> path;
    std::vector<float> radii;
    for (int k = 0; k < n; ++k) {
      const float t = static_cast<float>(k) / (n - 1);
      path.emplace_back(0.0f, yc + arch * std::sin(kPi * t), -Lt / 2 + Lt * t);
      const float base = t < 0.5f ? lerp(r_rear, Rb, smooth(2 * t)) : lerp(Rb, r_front, smooth(2 * t - 1));
      radii.push_back(base);
    }
    m.add("torso", "torso", tube(path, radii, 28, true, aspect));
  }

  // Neck and head.
  const float Rh = Rb * rng.uni(0.45f, 0.7f);
  const Vec3 shoulder(0.0f, yc + Rb * 0.3f, Lt / 2 - Rb * 0.3f);
  Vec3 head_c;
  if (rng.chance(0.85)) {
    const float Ln = rng.chance(0.15) ? Lt * rng.uni(1.0f, 1.4f) : Lt * rng.uni(0.25f, 0.8f);
    const float a = rad(rng.uni(25.0f, 70.0f));
    const Vec3 dir(0.0f, std::sin(a), std::cos(a));
    const Vec3 end = shoulder + Ln * dir;
    const auto path = curve(shoulder, shoulder + 0.35f * Ln * dir + Vec3(0, 0, 0.1f * Ln),
                            end - 0.35f * Ln * dir + Vec3(0, 0.05f * Ln, 0), end, spacing_for(Rb * 0.45f, 20));
    m.add("neck", "neck", tube(path, taper(path.size(), Rb * rng.uni(0.5f, 0.65f), Rh * 0.6f), 20, true));
    head_c = end + Vec3(0.0f, 0.2f * Rh, 0.3f * Rh);
  } else {
    head_c = shoulder + Vec3(0.0f, 0.4f * Rb, 0.6f * Rb + 0.6f * Rh);
  }
  {
    Mesh head = xf(synth::make_ellipsoid(Vec3(Rh * 0.85f, Rh * 0.9f, Rh * 1.1f), 3), T(head_c));
    const float sl = Rh * rng.uni(0.8f, 1.6f), droop = rng.uni(0.1f, 0.5f);
    const Vec3 s0 = head_c + Vec3(0, -0.1f * Rh, 0.4f * Rh);
    const Vec3 s1 = s0 + sl * Vec3(0.0f, -droop, 1.0f).normalized();
    const auto path = line(s0, s1, spacing_for(Rh * 0.45f, 20));
    synth::append(head, tube(path, taper(path.size(), Rh * 0.55f, Rh * rng.uni(0.3f, 0.45f)), 20, true));
    m.add("head", "head", head);
  }

  // Legs: a hip/knee/foot curve each, front knees forward, hind hocks back.
  const float xh = Rb * rng.uni(0.45f, 0.65f);
  const float zf = Lt / 2 - Rb * rng.uni(0.5f, 0.8f), zb = -Lt / 2 + Rb * rng.uni(0.5f, 0.8f);
  const float r_thigh = Rb * rng.uni(0.28f, 0.42f), r_ankle = r_thigh * rng.uni(0.4f, 0.6f);
  const float splay = Ll * rng.uni(0.0f, 0.08f);
  const bool paws = rng.chance(0.5);
  auto leg = [&](float z, float knee) {
    const float ytop = yc - Rb * 0.2f;
    const Vec3 hip(xh, ytop, z), foot(xh + splay, r_ankle, z + 0.1f * knee * Ll);
    const auto path = curve(hip, hip + Vec3(0.3f * splay, -0.35f * ytop, knee * 0.25f * Ll),
                            foot + Vec3(0, 0.35f * ytop, knee * 0.15f * Ll), foot, spacing_for(r_thigh, 16));
    Mesh l = tube(path, taper(path.size(), r_thigh, r_ankle, 0.7f), 16, true, 1.0f, Vec3::UnitZ());
    if (paws)
      synth::append(l, xf(synth::make_ellipsoid(Vec3(r_ankle * 1.3f, r_ankle * 0.9f, r_ankle * 1.8f), 2),
                          T(foot + Vec3(0.0f, 0.0f, r_ankle * 0.6f))));
    return l;
  };
  m.add_pair("leg", "leg_front", leg(zf, 0.2f));
  m.add_pair("leg", "leg_hind", leg(zb, -0.35f));

  if (rng.chance(0.85)) {
    const float lt = Lt * rng.uni(0.25f, 0.9f), rt = Rb * rng.uni(0.1f, 0.2f);
    const Vec3 t0(0.0f, yc + Rb * 0.2f, -Lt / 2 + Rb * 0.25f);
    const bool up = rng.chance(0.5);
    const Vec3 c1 = t0 + Vec3(0, up ? 0.3f * lt : 0.1f * lt, -0.4f * lt);
    const Vec3 t1 = t0 + (up ? Vec3(0, 0.55f * lt, -0.6f * lt) : Vec3(0, -0.75f * lt, -0.35f * lt));
    const auto path = curve(t0, c1, t1 + Vec3(0, up ? -0.1f * lt : 0.3f * lt, -0.1f * lt), t1, spacing_for(rt, 16));
    m.add("tail", "tail", tube(path, taper(path.size(), rt, rt * 0.25f), 16, true));
  }

  switch (rng.pick({0.2, 0.45, 0.35})) {
    case 1: {  // ears: flattened ellipsoids tilted outward
      const float tilt = rng.uni(10.0f, 45.0f);
      const Vec3 er(Rh * 0.3f, Rh * rng.uni(0.45f, 0.8f), Rh * 0.1f);
      m.add_pair("earhorn", "ear",
                 xf(synth::make_ellipsoid(er, 2), T(head_c + Vec3(Rh * 0.5f, Rh * 0.75f, -Rh * 0.2f)) * Rz(-tilt)));
      break;
    }
    case 2: {  // horns: curved tapered cones
      const float lh = Rh * rng.uni(0.8f, 2.2f), rh = Rh * rng.uni(0.12f, 0.2f);
      const Vec3 h0 = head_c + Vec3(Rh * 0.45f, Rh * 0.6f, -Rh * 0.1f);
      const float dx = rng.uni(0.3f, 0.9f), dy = rng.uni(0.4f, 1.0f), dz = rng.uni(-0.8f, 0.2f);
      const Vec3 h1 = h0 + lh * Vec3(dx, dy, dz).normalized();
      const Vec3 bend = Vec3(0, 0, -0.3f * lh);
      const auto path = curve(h0, h0 + (h1 - h0) * 0.35f + bend, h0 + (h1 - h0) * 0.7f + bend, h1, spacing_for(rh, 16));
      m.add_pair("earhorn", "horn", tube(path, taper(path.size(), rh, rh * 0.12f), 16, true));
      break;
    }
    default: break;
  }
}

// ---------------------------------------------------------------------------------------------
// Chair: support (seat), backsupport, leg, arm.

void build_chair(Rng& rng, Model& m) {
  const float edge = 0.025f;
  const float W = rng.uni(0.42f, 0.56f), D = rng.uni(0.4f, 0.52f), Ts = rng.uni(0.03f, 0.08f);
  const float Hs = rng.uni(0.4f, 0.5f);
  const int leg_style = rng.pick({0.4, 0.4, 0.2});  // square, round, office
  const bool office = leg_style == 2;
  if (office || rng.chance(0.3))
    m.add("support", "seat",
          xf(synth::make_superellipsoid(Vec3(W / 2, std::max(Ts, 0.05f) / 2, D / 2), rng.uni(4.0f, 8.0f), 28),
             T(0, Hs - Ts / 2, 0)));
  else
    m.add("support", "seat", xf(synth::make_box(Vec3(W, Ts, D), edge), T(0, Hs - Ts / 2, 0)));

  // Legs.
  const float lh = Hs - Ts;
  if (office) {
    const float rc = rng.uni(0.025f, 0.035f), spoke = rng.uni(0.26f, 0.34f), yb = rng.uni(0.06f, 0.09f);
    m.add("leg", "column", xf(synth::make_cylinder(rc, lh - yb + 0.01f, 24), T(0, yb, 0)));
    const bool casters = rng.chance(0.7);
    for (int k = 0; k < 5; ++k) {
      const float a = 90.0f + 72.0f * static_cast<float>(k);
      Mesh s = xf(synth::make_box(Vec3(spoke, 0.035f, 0.045f), edge), T(spoke / 2, yb, 0));
      if (casters) synth::append(s, xf(synth::make_ellipsoid(Vec3::Constant(0.028f), 2), T(spoke - 0.02f, 0.03f, 0)));
      m.add("leg", "spoke_" + std::to_string(k), xf(s, Ry(a)));
    }
  } else {
    const float s = rng.uni(0.03f, 0.05f), inset = rng.uni(0.0f, 0.03f), splay = rng.uni(0.0f, 6.0f);
    const float lx = W / 2 - s / 2 - inset, lz = D / 2 - s / 2 - inset;
    const float rtop = s * 0.55f, rbot = rtop * rng.uni(0.6f, 1.0f);
    Mesh leg = leg_style == 0 ? xf(synth::make_box(Vec3(s, lh, s), edge), T(0, -lh / 2, 0))
                              : xf(synth::make_frustum(rbot, rtop, lh, 16), T(0, -lh, 0));
    // Top of the leg at the origin; splay the foot outward.
    m.add_pair("leg", "leg_front", xf(leg, T(lx, lh, lz) * Rz(splay) * Rx(-splay)));
    m.add_pair("leg", "leg_back", xf(leg, T(lx, lh, -lz) * Rz(splay) * Rx(splay)));
    if (rng.chance(0.3)) {
      const float ys = rng.uni(0.1f, 0.2f);
      m.add_pair("leg", "stretcher",
                 xf(synth::make_box(Vec3(s * 0.6f, s * 0.6f, 2 * lz), edge), T(lx, ys, 0)));
    }
  }

  // Back.
  const float Hb = rng.uni(0.35f, 0.6f), tilt = rng.uni(0.0f, 15.0f), tb = rng.uni(0.025f, 0.05f);
  const Affine back_frame = T(0, Hs, -D / 2 + tb / 2) * Rx(-tilt);  // local: bottom at y = 0
  const int back_style = office ? 2 : rng.pick({0.45, 0.35, 0.2});
  if (back_style == 0) {
    const float bw = W * rng.uni(0.85f, 1.0f);
    m.add("backsupport", "back", xf(synth::make_box(Vec3(bw, Hb, tb), edge), back_frame * T(0, Hb / 2, 0)));
  } else if (back_style == 1) {
    const float s = rng.uni(0.03f, 0.045f), rail = rng.uni(0.06f, 0.1f);
    const float post_h = Hb + Ts;
    m.add_pair("backsupport", "back_post",
               xf(synth::make_box(Vec3(s, post_h, tb), edge), back_frame * T(W / 2 - s / 2, post_h / 2 - Ts, 0)));
    m.add("backsupport", "back_rail",
          xf(synth::make_box(Vec3(W - 2 * s + 0.01f, rail, tb * 0.8f), edge), back_frame * T(0, Hb - rail / 2, 0)));
    const int slats = rng.integer(2, 4);
    const bool vertical = rng.chance(0.5);
    for (int k = 0; k < slats; ++k) {
      const float t = (static_cast<float>(k) + 1.0f) / (static_cast<float>(slats) + 1.0f);
      Mesh slat = vertical ? xf(synth::make_box(Vec3(0.03f, Hb - rail + 0.01f, tb * 0.6f), edge),
                                T(lerp(-W / 2 + s, W / 2 - s, t), (Hb - rail) / 2, 0))
                           : xf(synth::make_box(Vec3(W - 2 * s + 0.01f, 0.035f, tb * 0.6f), edge),
                                T(0, (Hb - rail) * t, 0));
      m.add("backsupport", "back_slat_" + std::to_string(k), xf(slat, back_frame));
    }
  } else {
    const float lift = office ? rng.uni(0.08f, 0.15f) : 0.03f;
    m.add("backsupport", "back",
          xf(synth::make_superellipsoid(Vec3(W / 2 * 0.95f, Hb / 2, tb), rng.uni(3.0f, 6.0f), 28),
             back_frame * T(0, Hb / 2 + lift, 0)));
    if (office)  // the post joining the seat to the floating back
      m.add("backsupport", "back_post",
            xf(synth::make_box(Vec3(0.06f, lift + 0.25f * Hb + Ts, 0.025f), edge),
               back_frame * T(0, (lift + 0.25f * Hb - Ts) / 2, -tb * 0.6f)));
  }

  // Armrests.
  if (rng.chance(office ? 0.6 : 0.45)) {
    const float ha = rng.uni(0.18f, 0.26f), ps = rng.uni(0.025f, 0.04f);
    const float rw = rng.uni(0.04f, 0.07f), rt = rng.uni(0.025f, 0.04f), rl = D * rng.uni(0.75f, 0.95f);
    const float ax = W / 2 - ps / 2, az = D * rng.uni(0.1f, 0.3f);
    Mesh arm = xf(synth::make_box(Vec3(ps, ha, ps), edge), T(ax, Hs + ha / 2, az));
    synth::append(arm, xf(synth::make_box(Vec3(rw, rt, rl), edge), T(ax, Hs + ha + rt / 2, -D * 0.05f)));
    m.add_pair("arm", "arm", arm);
  }
}

// ---------------------------------------------------------------------------------------------
// Table: support (top), leg, apron, foot, stretcher.

void build_table(Rng& rng, Model& m) {
  const float edge = 0.05f;
  const float Ht = rng.uni(0.7f, 0.78f), tt = rng.uni(0.025f, 0.06f);
  const int style = rng.pick({0.5, 0.3, 0.2});  // four legs, pedestal, trestle
  if (style == 1) {
    const float r = rng.uni(0.4f, 0.6f), oval = rng.chance(0.35) ? rng.uni(1.15f, 1.5f) : 1.0f;
    m.add("support", "top",
          xf(synth::make_cylinder(r, tt, 48), T(0, Ht - tt, 0) * Affine::scaling(Vec3(oval, 1.0f, 1.0f))));
    const float rc = rng.uni(0.045f, 0.08f), bulge = rng.uni(1.0f, 1.8f), yb = rng.uni(0.04f, 0.08f);
    const float hc = Ht - tt - yb + 0.01f;
    std::vector<Vec2> prof = {{0, 0}, {rc * 1.4f, 0}, {rc, 0.12f * hc}, {rc * bulge, 0.35f * hc}, {rc, 0.6f * hc},
                              {rc * 0.9f, 0.9f * hc}, {rc * 1.6f, hc}, {0, hc}};
    m.add("leg", "column", xf(synth::make_lathe(prof, 28), T(0, yb, 0)));
    if (rng.chance(0.5)) {
      const float rf = r * rng.uni(0.5f, 0.75f);
      m.add("foot", "base",
            synth::make_lathe({{0, 0}, {rf, 0}, {rf, yb * 0.4f}, {rc * 1.5f, yb + 0.01f}, {0, yb + 0.01f}}, 40));
    } else {
      const int feet = rng.chance(0.5) ? 4 : 3;
      const float lf = r * rng.uni(0.55f, 0.8f);
      for (int k = 0; k < feet; ++k) {
        Mesh foot = xf(synth::make_box(Vec3(lf, yb + 0.01f, 0.05f), edge * 0.6f), T(lf / 2, (yb + 0.01f) / 2, 0));
        const float a = feet == 4 ? 45.0f + 90.0f * static_cast<float>(k) : 90.0f + 120.0f * static_cast<float>(k);
        m.add("foot", "foot_" + std::to_string(k), xf(foot, Ry(a)));
      }
    }
    return;
  }
  const float W = rng.uni(0.9f, 1.8f), D = rng.uni(0.6f, 1.0f);
  const float top_edge = W / 28.0f;
  if (rng.chance(0.25))
    m.add("support", "top",
          xf(synth::make_superellipsoid(Vec3(W / 2, tt / 2, D / 2), rng.uni(5.0f, 8.0f), 48), T(0, Ht - tt / 2, 0)));
  else
    m.add("support", "top", xf(synth::make_box(Vec3(W, tt, D), top_edge), T(0, Ht - tt / 2, 0)));
  const float lh = Ht - tt;
  if (style == 0) {
    const float s = rng.uni(0.04f, 0.08f), inset = rng.uni(0.03f, 0.1f);
    const float lx = W / 2 - s / 2 - inset, lz = D / 2 - s / 2 - inset;
    const bool round = rng.chance(0.4);
    Mesh leg = round ? synth::make_frustum(s * 0.35f, s * 0.55f, lh, 20)
                     : xf(synth::make_box(Vec3(s, lh, s), edge), T(0, lh / 2, 0));
    m.add_pair("leg", "leg_front", xf(leg, T(lx, 0, lz)));
    m.add_pair("leg", "leg_back", xf(leg, T(lx, 0, -lz)));
    const float ah = rng.uni(0.06f, 0.12f), at = 0.02f;
    m.add_pair("apron", "apron_side",
               xf(synth::make_box(Vec3(at, ah, 2 * lz - s), edge), T(lx, lh - ah / 2, 0)));
    m.add("apron", "apron_front", xf(synth::make_box(Vec3(2 * lx - s, ah, at), edge), T(0, lh - ah / 2, lz)));
    m.add("apron", "apron_back", xf(synth::make_box(Vec3(2 * lx - s, ah, at), edge), T(0, lh - ah / 2, -lz)));
    if (rng.chance(0.35)) {
      const float ys = rng.uni(0.1f, 0.25f), st = s * 0.5f;
      m.add_pair("stretcher", "stretcher_side", xf(synth::make_box(Vec3(st, st, 2 * lz), edge), T(lx, ys, 0)));
      m.add("stretcher", "stretcher_middle", xf(synth::make_box(Vec3(2 * lx, st, st), edge), T(0, ys, 0)));
    }
  } else {
    const float px = W / 2 - rng.uni(0.1f, 0.2f), pw = rng.uni(0.04f, 0.07f), pd = D * rng.uni(0.3f, 0.6f);
    const float fh = rng.uni(0.04f, 0.07f);
    m.add_pair("leg", "trestle",
               xf(synth::make_box(Vec3(pw, lh - fh + 0.01f, pd), edge), T(px, fh + (lh - fh) / 2, 0)));
    m.add_pair("foot", "foot", xf(synth::make_box(Vec3(pw * 1.6f, fh, D * 0.85f), edge), T(px, fh / 2, 0)));
    const float ys = rng.uni(0.15f, 0.35f);
    m.add("stretcher", "stretcher",
          xf(synth::make_box(Vec3(2 * px, rng.uni(0.05f, 0.1f), 0.04f), edge), T(0, ys, 0)));
  }
}

// ---------------------------------------------------------------------------------------------
// Lamp: base, pole, arm, shade.

void build_lamp(Rng& rng, Model& m) {
  const int style = rng.pick({0.35, 0.35, 0.3});  // floor, desk, table
  const int segs = 32;
  if (style == 0) {
    const float rb = rng.uni(0.14f, 0.22f), hb = rng.uni(0.02f, 0.05f);
    m.add("base", "base", synth::make_lathe({{0, 0}, {rb, 0}, {rb, hb * 0.6f}, {rb * 0.8f, hb}, {0, hb}}, 40));
    const float rp = rng.uni(0.01f, 0.018f), hp = rng.uni(1.3f, 1.7f);
    m.add("pole", "pole", xf(synth::make_cylinder(rp, hp, 20), T(0, hb * 0.5f, 0)));
    const float sb = rng.uni(0.18f, 0.26f), st = sb * rng.uni(0.55f, 0.9f), sh = rng.uni(0.2f, 0.3f);
    const float wall = rng.uni(0.006f, 0.01f);
    if (rng.chance(0.4)) {  // arc lamp: the arm carries a hanging shade forward
      const float reach = rng.uni(0.5f, 1.0f), drop = rng.uni(0.2f, 0.5f);
      const Vec3 p0(0, hp, 0), p3(0, hp - drop, reach);
      const auto path = curve(p0, p0 + Vec3(0, 0.35f, 0.1f), p3 + Vec3(0, 0.45f, -0.05f), p3, spacing_for(rp, 16));
      Mesh arm = tube(path, std::vector<float>(path.size(), rp * 0.8f), 16, true);
      m.add("arm", "arm", arm);
      m.add("shade", "shade", xf(make_shell(sb, st * 0.6f, sh, wall, segs), T(p3 - Vec3(0, sh, 0))));
    } else {
      m.add("shade", "shade", xf(make_shell(sb, st, sh, wall, segs), T(0, hp - sh * 0.6f, 0)));
    }
  } else if (style == 1) {
    const bool box_base = rng.chance(0.5);
    const float bs = rng.uni(0.15f, 0.22f), bh = rng.uni(0.025f, 0.05f);
    if (box_base)
      m.add("base", "base", xf(synth::make_superellipsoid(Vec3(bs / 2, bh / 2, bs * 0.6f), 6.0f, 24), T(0, bh / 2, 0)));
    else
      m.add("base", "base", synth::make_lathe({{0, 0}, {bs * 0.55f, 0}, {bs * 0.45f, bh}, {0, bh}}, 40));
    const float rp = rng.uni(0.012f, 0.02f), hp = rng.uni(0.05f, 0.15f);
    m.add("pole", "pole", xf(synth::make_cylinder(rp, hp + bh * 0.5f, 20), T(0, bh * 0.5f, -bs * 0.1f)));
    const float a1 = rng.uni(0.25f, 0.4f), a2 = rng.uni(0.25f, 0.4f), ra = rp * 0.6f;
    const float lean = rng.uni(5.0f, 30.0f), reach = rng.uni(0.0f, 30.0f);
    const Vec3 p0(0, bh + hp, -bs * 0.1f);
    const Vec3 p1 = p0 + a1 * Vec3(0, std::cos(rad(lean)), -std::sin(rad(lean)));
    const Vec3 p2 = p1 + a2 * Vec3(0, std::sin(rad(reach)), std::cos(rad(reach)));
    auto path1 = line(p0, p1, spacing_for(ra, 12)), path2 = line(p1, p2, spacing_for(ra, 12));
    Mesh arm = tube(path1, std::vector<float>(path1.size(), ra), 12, true);
    synth::append(arm, tube(path2, std::vector<float>(path2.size(), ra), 12, true));
    synth::append(arm, xf(synth::make_ellipsoid(Vec3::Constant(ra * 2.0f), 2), T(p1)));
    m.add("arm", "arm", arm);
    const float sb = rng.uni(0.07f, 0.1f), st = rng.uni(0.02f, 0.03f), sh = rng.uni(0.1f, 0.15f);
    const float aim = rng.uni(20.0f, 45.0f);
    Mesh shade = xf(make_shell(sb, st, sh, 0.004f, segs), T(0, -sh, 0));
    synth::append(shade, xf(synth::make_cylinder(st * 1.2f, 0.04f, 20), T(0, -0.02f, 0)));
    m.add("shade", "shade", xf(shade, T(p2) * Rx(-aim)));
  } else {
    const float rb = rng.uni(0.08f, 0.14f), hb = rng.uni(0.2f, 0.35f), neck = rng.uni(0.25f, 0.45f);
    const float belly = rng.uni(0.35f, 0.6f);
    m.add("base", "base",
          synth::make_lathe({{0, 0},
                             {rb * 0.7f, 0},
                             {rb, belly * hb * 0.5f},
                             {rb, belly * hb},
                             {rb * neck * 1.3f, hb * 0.9f},
                             {rb * neck, hb},
                             {0, hb}},
                            36));
    const float rp = rng.uni(0.01f, 0.015f), hp = rng.uni(0.12f, 0.22f);
    m.add("pole", "pole", xf(synth::make_cylinder(rp, hp + 0.02f, 20), T(0, hb - 0.01f, 0)));
    const float sb = rng.uni(0.16f, 0.24f), st = sb * rng.uni(0.7f, 1.0f), sh = rng.uni(0.2f, 0.28f);
    m.add("shade", "shade", xf(make_shell(sb, st, sh, rng.uni(0.005f, 0.009f), 40), T(0, hb + hp - sh * 0.7f, 0)));
  }
}

// ---------------------------------------------------------------------------------------------
// Vehicle: body, cabin, wheel, spoiler.

void build_vehicle(Rng& rng, Model& m) {
  const int style = rng.pick({0.4, 0.25, 0.2, 0.15});  // sedan, hatchback, van, pickup
  const float L = rng.uni(3.8f, 5.0f), W = rng.uni(1.7f, 2.0f), Hb = rng.uni(0.55f, 0.75f);
  const float Rw = rng.uni(0.32f, 0.45f), clearance = rng.uni(0.15f, 0.25f);
  const float yb = clearance + Hb / 2;
  const float hood = rng.uni(0.1f, 0.35f);
  m.add("body", "body",
        deformed(synth::make_superellipsoid(Vec3(W / 2, Hb / 2, L / 2), rng.uni(3.0f, 6.0f), 32), [&](Vec3 v) -> Vec3 {
          const float s = std::max(0.0f, v.z() / (L / 2));
          v.y() += yb - hood * s * s * std::max(0.0f, v.y());
          return v;
        }));
  const float Hc = rng.uni(0.45f, 0.6f) * (style == 2 ? 1.4f : 1.0f);
  float Lc, zc;
  switch (style) {
    case 0: Lc = L * rng.uni(0.42f, 0.52f), zc = L * rng.uni(-0.12f, 0.02f); break;
    case 1: Lc = L * rng.uni(0.5f, 0.6f), zc = -L / 2 + Lc / 2 + L * 0.04f; break;
    case 2: Lc = L * rng.uni(0.7f, 0.8f), zc = -L / 2 + Lc / 2 + L * 0.03f; break;
    default: Lc = L * rng.uni(0.28f, 0.35f), zc = L * rng.uni(0.0f, 0.1f);
  }
  const float ycab = clearance + Hb + Hc / 2 - Hc * 0.25f;
  const float tx = rng.uni(0.1f, 0.25f), tz = rng.uni(0.15f, 0.35f);
  const float cw = W / 2 * rng.uni(0.8f, 0.92f), cp = rng.uni(3.0f, 5.0f);
  m.add("cabin", "cabin",
        deformed(synth::make_superellipsoid(Vec3(cw, Hc / 2, Lc / 2), cp, 24), [&](Vec3 v) -> Vec3 {
                   const float t = std::clamp(v.y() / Hc + 0.5f, 0.0f, 1.0f);
                   v.x() *= 1.0f - tx * t;
                   v.z() *= 1.0f - tz * t;
                   return v + Vec3(0, ycab, zc);
                 }));

  // Wheels: rounded tyres with a recessed hub, axle along x.
  const float Ww = rng.uni(0.22f, 0.32f), rec = 0.02f;
  const int arc = 4;
  std::vector<Vec2> prof = {{0, -Ww / 2 + rec}, {Rw * 0.55f, -Ww / 2 + rec}, {Rw * 0.62f, -Ww / 2}};
  const float cr = 0.12f * Rw;
  for (int k = 0; k <= arc; ++k) {  // lower shoulder
    const float a = -kPi / 2 + kPi / 2 * static_cast<float>(k) / arc;
    prof.emplace_back(Rw - cr + cr * std::cos(a), -Ww / 2 + cr + cr * std::sin(a));
  }
  for (int k = 0; k <= arc; ++k) {  // upper shoulder
    const float a = kPi / 2 * static_cast<float>(k) / arc;
    prof.emplace_back(Rw - cr + cr * std::cos(a), Ww / 2 - cr + cr * std::sin(a));
  }
  prof.insert(prof.end(), {{Rw * 0.62f, Ww / 2}, {Rw * 0.55f, Ww / 2 - rec}, {0, Ww / 2 - rec}});
  const Mesh wheel = xf(synth::make_lathe(prof, 32), Rz(90.0f));
  const float wx = W / 2 - Ww * 0.35f, wb = L * rng.uni(0.56f, 0.64f);
  m.add_pair("wheel", "wheel_front", xf(wheel, T(wx, Rw, wb / 2)));
  m.add_pair("wheel", "wheel_rear", xf(wheel, T(wx, Rw, -wb / 2)));
  if (style >= 2 && rng.chance(0.35)) m.add_pair("wheel", "wheel_rear2", xf(wheel, T(wx, Rw, -wb / 2 + 2.3f * Rw)));

  if (style <= 1 && rng.chance(0.4)) {
    const float span = W * rng.uni(0.75f, 0.9f), chord = rng.uni(0.2f, 0.3f), lift = rng.uni(0.12f, 0.2f);
    const float top = clearance + Hb, z = -L / 2 + chord + rng.uni(0.02f, 0.1f);
    WingSpec sw;
    sw.span = span;
    sw.root_chord = sw.tip_chord = chord;
    sw.thickness = 0.12f;
    Mesh sp = xf(make_wing(sw), T(-span / 2, top + lift, z) * Rx(rng.uni(-4.0f, 8.0f)));
    for (float sx : {-0.3f, 0.3f})
      synth::append(sp, xf(synth::make_box(Vec3(0.03f, lift + 0.08f, 0.08f), 0.03f),
                           T(sx * span, top + lift / 2 - 0.04f, z - chord * 0.5f)));
    m.add("spoiler", "spoiler", sp);
  }
}

struct ClassDef {
  const char* name;
  void (*build)(Rng&, Model&);
};

const std::vector<ClassDef>& class_table() {
  static const std::vector<ClassDef> table = {
      {"Airplane", build_airplane}, {"Spaceship", build_spaceship}, {"FourLeg", build_fourleg},
      {"Chair", build_chair},       {"Table", build_table},         {"Lamp", build_lamp},
      {"Vehicle", build_vehicle}};
  return table;
}

const ClassDef& find_class(const std::string& name) {
  for (const auto& c : class_table())
    if (name == c.name) return c;
  std::string known;
  for (const auto& c : class_table()) known += std::string(known.empty() ? "" : ", ") + c.name;
  throw InputError("synthetic library: unknown class '" + name + "' (known: " + known + ")");
}

}  // namespace

std::vector<std::string> generator_classes() {
  std::vector<std::string> out;
  for (const auto& c : class_table()) out.emplace_back(c.name);
  return out;
}

Mesh generate_model(const std::string& class_name, int index, std::uint64_t seed,
                    std::vector<std::string>* face_labels) {
  const ClassDef& def = find_class(class_name);
  if (index < 0) throw InputError("generate_model: index must be >= 0, got " + std::to_string(index));
  Rng rng(model_seed(seed, class_name, index));
  Model model;
  def.build(rng, model);
  if (face_labels) *face_labels = std::move(model.labels);
  return std::move(model.mesh);
}

GenerateLibraryResult generate_library(const std::filesystem::path& out_dir, const GenerateLibraryOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  if (options.models_per_class < 1)
    throw InputError("generate_library: models_per_class must be >= 1, got " +
                     std::to_string(options.models_per_class));
  std::vector<std::string> classes = options.classes.empty() ? generator_classes() : options.classes;
  for (const auto& c : classes) find_class(c);  // validates names
  // Ids follow each class's position in the full table so a subset keeps the same ids.
  const auto all = generator_classes();
  GenerateLibraryResult result;
  result.num_classes = static_cast<int>(classes.size());
  result.models.resize(classes.size() * static_cast<size_t>(options.models_per_class));
  for (size_t ci = 0; ci < classes.size(); ++ci) {
    const auto dir = out_dir / classes[ci];
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec || !std::filesystem::is_directory(dir))
      throw InputError("generate_library: cannot create directory " + dir.string() +
                       (ec ? ": " + ec.message() : std::string(": a file is in the way")));
    const int position = static_cast<int>(std::find(all.begin(), all.end(), classes[ci]) - all.begin());
    for (int i = 0; i < options.models_per_class; ++i) {
      auto& info = result.models[ci * static_cast<size_t>(options.models_per_class) + static_cast<size_t>(i)];
      info.class_name = classes[ci];
      info.id = position * options.models_per_class + i + 1;
      info.off_path = dir / (std::to_string(info.id) + ".off");
      info.labels_path = dir / (std::to_string(info.id) + "_labels.txt");
    }
  }
  tbb::parallel_for(size_t{0}, result.models.size(), [&](size_t k) {
    auto& info = result.models[k];
    const int index = static_cast<int>(k % static_cast<size_t>(options.models_per_class));
    std::vector<std::string> labels;
    const Mesh mesh = generate_model(info.class_name, index, options.seed, &labels);
    synth::write_off(info.off_path, mesh);
    synth::write_face_labels(info.labels_path, labels);
    if (options.write_segmentations) {
      const auto seg_dir = info.off_path.parent_path() / (std::to_string(info.id) + "_seg");
      std::error_code ec;
      std::filesystem::create_directories(seg_dir, ec);
      if (ec) throw InputError("generate_library: cannot create directory " + seg_dir.string() + ": " + ec.message());
      synth::write_segmentation(seg_dir / "0.seg", mesh.face_node);
    }
    info.num_vertices = mesh.num_vertices();
    info.num_faces = mesh.num_faces();
    for (const auto& l : labels)
      if (std::find(info.labels.begin(), info.labels.end(), l) == info.labels.end()) info.labels.push_back(l);
  });
  for (const auto& info : result.models) result.total_faces += info.num_faces;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace inspire
