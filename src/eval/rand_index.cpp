#include "eval/rand_index.h"

#include <algorithm>
#include <cstdint>
#include <string>
#include <unordered_map>

#include "core/error.h"

namespace inspire {

namespace {

// Maps arbitrary int labels to 0..L-1 in order of first appearance.
std::vector<int> densify(std::span<const int> labels, int& count) {
  std::vector<int> out(labels.size());
  int lo = 0, hi = -1;
  if (!labels.empty()) {
    const auto [mn, mx] = std::minmax_element(labels.begin(), labels.end());
    lo = *mn;
    hi = *mx;
  }
  const long long range = static_cast<long long>(hi) - lo + 1;
  count = 0;
  if (range > 0 && range <= 4 * static_cast<long long>(labels.size()) + 1024) {
    std::vector<int> map(static_cast<size_t>(range), -1);
    for (size_t i = 0; i < labels.size(); ++i) {
      int& m = map[static_cast<size_t>(labels[i] - lo)];
      if (m < 0) m = count++;
      out[i] = m;
    }
  } else {
    std::unordered_map<int, int> map;
    map.reserve(labels.size());
    for (size_t i = 0; i < labels.size(); ++i) {
      auto [it, fresh] = map.try_emplace(labels[i], count);
      if (fresh) ++count;
      out[i] = it->second;
    }
  }
  return out;
}

double pairs(std::int64_t n) { return 0.5 * static_cast<double>(n) * static_cast<double>(n - 1); }

}  // namespace

double rand_index_error(std::span<const int> a, std::span<const int> b) {
  if (a.size() != b.size())
    throw InputError("rand index: labelings have different lengths (" + std::to_string(a.size()) + " and " +
                     std::to_string(b.size()) + " faces)");
  const std::int64_t f = static_cast<std::int64_t>(a.size());
  if (f < 2) return 0.0;
  int la = 0, lb = 0;
  const std::vector<int> da = densify(a, la), db = densify(b, lb);
  std::vector<std::int64_t> ca(static_cast<size_t>(la), 0), cb(static_cast<size_t>(lb), 0);
  for (std::int64_t i = 0; i < f; ++i) {
    ++ca[static_cast<size_t>(da[static_cast<size_t>(i)])];
    ++cb[static_cast<size_t>(db[static_cast<size_t>(i)])];
  }
  double same_a = 0, same_b = 0, same_both = 0;
  for (auto c : ca) same_a += pairs(c);
  for (auto c : cb) same_b += pairs(c);
  // Contingency table: dense when small (the usual case: tens of segments), else sparse.
  const std::int64_t cells = static_cast<std::int64_t>(la) * lb;
  if (cells <= 4 * f + (1 << 16)) {
    std::vector<std::int64_t> n(static_cast<size_t>(cells), 0);
    for (std::int64_t i = 0; i < f; ++i)
      ++n[static_cast<size_t>(da[static_cast<size_t>(i)]) * static_cast<size_t>(lb) +
          static_cast<size_t>(db[static_cast<size_t>(i)])];
    for (auto c : n) same_both += pairs(c);
  } else {
    std::unordered_map<std::int64_t, std::int64_t> n;
    n.reserve(static_cast<size_t>(f));
    for (std::int64_t i = 0; i < f; ++i)
      ++n[static_cast<std::int64_t>(da[static_cast<size_t>(i)]) * lb + db[static_cast<size_t>(i)]];
    for (const auto& [key, c] : n) same_both += pairs(c);
  }
  const double disagree = same_a + same_b - 2.0 * same_both;
  return std::clamp(disagree / pairs(f), 0.0, 1.0);
}

double rand_index_error_mean(std::span<const int> labels, const std::vector<std::vector<int>>& references) {
  if (references.empty()) throw InputError("rand index: no reference segmentations");
  double sum = 0;
  for (const auto& r : references) sum += rand_index_error(labels, r);
  return sum / static_cast<double>(references.size());
}

}  // namespace inspire
