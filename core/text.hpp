#pragma once
// Comma lists as flags and config keys give them: "a,b,c".
#include <string>
#include <string_view>
#include <vector>

namespace fxr {

// The non-empty items of `list` between its commas ("a,,b" -> {a, b}; "" -> none).
inline std::vector<std::string> split_commas(std::string_view list) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start < list.size()) {
    size_t comma = list.find(',', start);
    if (comma == std::string_view::npos) comma = list.size();
    if (comma > start) out.emplace_back(list.substr(start, comma - start));
    start = comma + 1;
  }
  return out;
}

}  // namespace fxr
