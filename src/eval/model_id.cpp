#include "eval/model_id.h"

#include <cctype>
#include <functional>
#include <string>

namespace inspire {

std::int64_t model_id_of(const std::filesystem::path& file) {
  const std::string stem = file.stem().string();
  std::size_t end = stem.size();
  while (end > 0 && !std::isdigit(static_cast<unsigned char>(stem[end - 1]))) --end;
  std::size_t begin = end;
  while (begin > 0 && std::isdigit(static_cast<unsigned char>(stem[begin - 1]))) --begin;
  if (begin == end) return static_cast<std::int64_t>(std::hash<std::string>{}(stem) >> 1);
  std::int64_t id = 0;
  for (std::size_t i = begin; i < end && i < begin + 17; ++i) id = id * 10 + (stem[i] - '0');
  return id;
}

}  // namespace inspire
