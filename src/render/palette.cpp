#include "render/palette.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace inspire {

namespace {

// Hand-picked: red, blue, green, orange, purple, cyan, yellow, pink, brown, lime, navy, teal.
// Minimum pairwise RGB distance 0.316 (navy / teal); at least 0.39 from kUnlabeledColor,
// 0.48 from black and 0.6 from white.
constexpr float kTable[12][3] = {
    {0.90f, 0.10f, 0.10f}, {0.12f, 0.40f, 0.85f}, {0.15f, 0.65f, 0.20f}, {1.00f, 0.60f, 0.05f},
    {0.55f, 0.25f, 0.75f}, {0.10f, 0.80f, 0.85f}, {0.95f, 0.90f, 0.15f}, {0.95f, 0.45f, 0.75f},
    {0.55f, 0.30f, 0.10f}, {0.65f, 0.90f, 0.35f}, {0.10f, 0.15f, 0.45f}, {0.00f, 0.45f, 0.45f},
};
constexpr int kTableSize = 12;

Vec3 hsv_to_rgb(float h, float s, float v) {
  h = (h - std::floor(h)) * 6.0f;
  const int sector = std::min(static_cast<int>(h), 5);
  const float f = h - static_cast<float>(sector);
  const float p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  switch (sector) {
    case 0: return {v, t, p};
    case 1: return {q, v, p};
    case 2: return {p, v, t};
    case 3: return {p, q, v};
    case 4: return {t, p, v};
    default: return {v, p, q};
  }
}

}  // namespace

Vec3 segment_color(int i) {
  if (i < 0) return kUnlabeledColor;
  if (i < kTableSize) return Vec3(kTable[i][0], kTable[i][1], kTable[i][2]);
  const int k = i - kTableSize;
  // Golden-angle hue steps (fraction 0.381966 of the circle) never repeat a hue exactly; the
  // three saturation/value levels separate colours whose hues come close.
  constexpr float kLevels[3][2] = {{0.85f, 0.95f}, {0.60f, 0.75f}, {0.95f, 0.60f}};
  const float hue = 0.07f + 0.381966f * static_cast<float>(k);
  const auto& lv = kLevels[k % 3];
  return hsv_to_rgb(hue, lv[0], lv[1]);
}

std::vector<Vec3> distinct_colors(int n) {
  std::vector<Vec3> out;
  for (int i = 0; i < n; ++i) out.push_back(segment_color(i));
  return out;
}

std::vector<Vec3> face_colors_from_labels(const std::vector<int>& face_label) {
  std::map<int, int> rank;
  for (int l : face_label)
    if (l >= 0) rank.emplace(l, 0);
  int r = 0;
  for (auto& [label, idx] : rank) idx = r++;
  std::vector<Vec3> out;
  out.reserve(face_label.size());
  for (int l : face_label) out.push_back(l >= 0 ? segment_color(rank[l]) : kUnlabeledColor);
  return out;
}

}  // namespace inspire
