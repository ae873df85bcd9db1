// Part-level agreement of a segmentation with reference parts: for every reference part, the
// best intersection-over-union (by surface area) of one of our segments with it. Not in the
// Princeton benchmark, whose Rand Index is dominated by the large segments and barely weighs
// whether a small part (a leg, a finger, an antenna) is a segment of its own; that is what part
// suggestions need (a suggestion is one segment). Its use here follows the oracle measurement of
// issue 4 (library segments replaced by the labels' connected pieces: part completion gains;
// figures in docs/experiments/eval.md#part-overlap).
#pragma once

#include <vector>

namespace inspire {

struct PartOverlapOptions {
  double min_part_share = 0.01;  // reference parts below this share of the area are not counted
  double match_iou = 0.5;        // a part is matched when its best IoU is at least this
  double inside_coverage = 0.7;  // an unmatched part with this share in one segment counts as merged
  double split_coverage = 0.5;   // an unmatched part with less than this in every segment counts as split
};

struct PartOverlapResult {
  int parts = 0;          // reference parts counted
  double mean_iou = 0;    // mean over them of the best IoU with one segment, in [0, 1]
  double recall = 0;      // share of them matched (best IoU >= match_iou)
  // Why the others were missed, as shares of all counted parts (recall + merged + split <= 1;
  // the rest straddle segment boundaries): merged, most of the part (>= inside_coverage) lies in
  // one larger segment (too few segments); split, no segment holds split_coverage of it (too many).
  double merged = 0;
  double split = 0;
};

// segments, reference: one id per face (F entries each, ids >= 0; negative ids belong to no
// segment or part); face_area: F areas (any unit, >= 0). Throws InputError when the sizes differ.
// No counted part (or zero area) gives parts = 0 and zeros.
PartOverlapResult part_overlap(const std::vector<int>& segments, const std::vector<int>& reference,
                               const std::vector<float>& face_area, const PartOverlapOptions& options = {});

}  // namespace inspire
