#pragma once
// Numeric flags checked before they are converted, and refused in words:
// "--epochs: a whole number >= 1, got -3" (CLI11's own checks print the
// limits of double and exit 105). The words also show in --help.
#include <CLI/CLI.hpp>
#include <cstdint>
#include <limits>

namespace fxr::cli {

// A whole number in [lo, hi] (hi at its default: no upper limit).
CLI::Validator whole_number(int64_t lo, int64_t hi = std::numeric_limits<int64_t>::max());
// A finite number in [lo, hi], or in (lo, hi] when `above` (lo excluded).
CLI::Validator number(double lo, double hi = std::numeric_limits<double>::infinity(), bool above = false);
// A number > 0.
inline CLI::Validator positive_number() { return number(0, std::numeric_limits<double>::infinity(), true); }

}  // namespace fxr::cli
