#pragma once
// Network variants and sizes (no torch here: the CLI and configs use these).
#include <string>

namespace fxr::train {

enum class Variant { None, Conv, Full };

// Throws fxr::Error for anything but none, conv, full.
Variant parse_variant(const std::string& name);
std::string variant_name(Variant v);

struct NetworkSizes {
  int conv1 = 32, conv2 = 32, kernel = 3;  // per-region 1D-conv channels and width
  int hidden = 64;                         // region and group vectors
  int head_hidden = 32;                    // per-target head (full)
  int mlp_hidden = 256;                    // the shared MLP (none, conv)
};

}  // namespace fxr::train
