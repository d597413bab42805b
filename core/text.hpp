#pragma once
// Lists as flags and config keys give them: "a,b,c" (and "a+b" inside an item).
#include <string>
#include <string_view>
#include <vector>

namespace fxr {

// The non-empty items of `list` between its `separator`s, each without the
// spaces, tabs and line breaks around it ("a, ,b" -> {a, b}; "" -> none): a
// YAML value folded over lines, or "a, b" typed on a command line, names the
// same items as "a,b" (a name never holds them).
inline std::vector<std::string> split_on(std::string_view list, char separator) {
  constexpr std::string_view kSpace = " \t\r\n";
  std::vector<std::string> out;
  size_t start = 0;
  while (start < list.size()) {
    size_t end = list.find(separator, start);
    if (end == std::string_view::npos) end = list.size();
    std::string_view item = list.substr(start, end - start);
    const size_t first = item.find_first_not_of(kSpace);
    if (first != std::string_view::npos) {
      item = item.substr(first, item.find_last_not_of(kSpace) - first + 1);
      out.emplace_back(item);
    }
    start = end + 1;
  }
  return out;
}

inline std::vector<std::string> split_commas(std::string_view list) { return split_on(list, ','); }

}  // namespace fxr
