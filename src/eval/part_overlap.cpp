#include "eval/part_overlap.h"

#include <algorithm>
#include <map>
#include <string>
#include <utility>

#include "core/error.h"

namespace inspire {

PartOverlapResult part_overlap(const std::vector<int>& segments, const std::vector<int>& reference,
                               const std::vector<float>& face_area, const PartOverlapOptions& o) {
  if (segments.size() != reference.size() || segments.size() != face_area.size())
    throw InputError("part overlap: " + std::to_string(segments.size()) + " segment ids, " + std::to_string(reference.size()) +
                     " reference ids and " + std::to_string(face_area.size()) + " face areas (must be equal)");
  std::map<int, double> seg_area, part_area;
  std::map<std::pair<int, int>, double> both;  // (part, segment) -> shared area
  double total = 0;
  for (std::size_t f = 0; f < segments.size(); ++f) {
    const double a = std::max(0.0, static_cast<double>(face_area[f]));
    total += a;
    if (segments[f] >= 0) seg_area[segments[f]] += a;
    if (reference[f] >= 0) part_area[reference[f]] += a;
    if (segments[f] >= 0 && reference[f] >= 0) both[{reference[f], segments[f]}] += a;
  }
  PartOverlapResult r;
  if (!(total > 0)) return r;
  std::map<int, double> best, held;  // per part: best IoU; largest share of it in one segment
  for (const auto& [key, shared] : both) {
    const auto [part, seg] = key;
    const double uni = part_area[part] + seg_area[seg] - shared;
    if (uni > 0) best[part] = std::max(best[part], shared / uni);
    if (part_area[part] > 0) held[part] = std::max(held[part], shared / part_area[part]);
  }
  int matched = 0, merged = 0, split = 0;
  for (const auto& [part, area] : part_area) {
    if (area < o.min_part_share * total) continue;
    const double iou = best.count(part) ? best[part] : 0.0;
    const double in_one = held.count(part) ? held[part] : 0.0;
    ++r.parts;
    r.mean_iou += iou;
    if (iou >= o.match_iou)
      ++matched;
    else if (in_one >= o.inside_coverage)
      ++merged;
    else if (in_one < o.split_coverage)
      ++split;
  }
  if (r.parts > 0) {
    r.mean_iou /= r.parts;
    r.recall = static_cast<double>(matched) / r.parts;
    r.merged = static_cast<double>(merged) / r.parts;
    r.split = static_cast<double>(split) / r.parts;
  }
  return r;
}

}  // namespace inspire
