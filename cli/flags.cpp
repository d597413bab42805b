#include "cli/flags.hpp"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <string>

namespace fxr::cli {
namespace {

std::string text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace

CLI::Validator whole_number(int64_t lo, int64_t hi) {
  const bool open = hi == std::numeric_limits<int64_t>::max();
  const std::string words = open ? "a whole number >= " + std::to_string(lo)
                                 : "a whole number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [=](std::string& v) -> std::string {
        int64_t x = 0;
        const char* end = v.data() + v.size();
        const auto [ptr, ec] = std::from_chars(v.data(), end, x);
        // Out of int64's range is out of ours: the limit is what to say.
        const bool parsed = !v.empty() && ptr == end && (ec == std::errc() || ec == std::errc::result_out_of_range);
        if (!parsed || ec != std::errc() || x < lo || x > hi) return words + ", got " + v;
        return {};
      },
      words);
}

CLI::Validator number(double lo, double hi, bool above) {
  const std::string low = above ? "> " + text(lo) : ">= " + text(lo);
  const std::string words =
      std::isinf(hi) ? "a number " + low : above ? "a number in (" + text(lo) + ", " + text(hi) + "]"
                                                 : "a number in [" + text(lo) + ", " + text(hi) + "]";
  return CLI::Validator(
      [=](std::string& v) -> std::string {
        char* end = nullptr;
        const double x = v.empty() ? std::numeric_limits<double>::quiet_NaN() : std::strtod(v.c_str(), &end);
        const bool ok = end == v.c_str() + v.size() && std::isfinite(x) && (above ? x > lo : x >= lo) && x <= hi;
        return ok ? std::string() : words + ", got " + v;
      },
      words);
}

}  // namespace fxr::cli
