// Distinct colours for segments / parts, for rendering segmentations and suggestions.
#pragma once

#include <vector>

#include "core/mesh.h"

namespace inspire {

// Neutral grey for faces without a segment (label < 0); distinct from every palette colour.
inline const Vec3 kUnlabeledColor(0.62f, 0.62f, 0.62f);
// Highlight colour for suggested parts on a faint source model; palette colour 0 is the same.
inline const Vec3 kHighlightColor(0.90f, 0.10f, 0.10f);

// Colour of segment `i` (i >= 0), RGB in [0, 1]. The first 12 are a hand-picked table of
// well-separated saturated colours (pairwise RGB distance >= 0.3, none close to white, black
// or kUnlabeledColor); beyond that hues step by the golden angle through three
// saturation/value levels, so consecutive segments always differ clearly in hue. Deterministic.
// i < 0 gives kUnlabeledColor.
Vec3 segment_color(int i);

// The first n segment colours (n >= 0; negative n gives none).
std::vector<Vec3> distinct_colors(int n);

// Per-face colours for a per-face segment labelling (F entries, any non-negative integers;
// label < 0 = unlabeled, coloured kUnlabeledColor). Labels are mapped to palette entries in
// increasing label order (the smallest label gets colour 0), so sparse or 1-based labels
// still use the best-separated colours. Returns F RGB triples in [0, 1], ready for
// RenderItem::face_colors.
std::vector<Vec3> face_colors_from_labels(const std::vector<int>& face_label);

}  // namespace inspire
