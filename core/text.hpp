#pragma once
// Lists as flags and config keys give them: "a,b,c" (and "a+b" inside an item).
#include <string>
#include <string_view>
#include <vector>

namespace fxr {

// The non-empty items of `list` between its `separator`s ("a,,b" -> {a, b}; "" -> none).
inline std::vector<std::string> split_on(std::string_view list, char separator) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start < list.size()) {
    size_t end = list.find(separator, start);
    if (end == std::string_view::npos) end = list.size();
    if (end > start) out.emplace_back(list.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

inline std::vector<std::string> split_commas(std::string_view list) { return split_on(list, ','); }

}  // namespace fxr
