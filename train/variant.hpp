#pragma once
// Network variants and sizes (no torch here: the CLI and configs use these).
#include <string>

namespace fxr::train {

enum class Variant { None, Conv, Full };

// LeakyReLU's negative slope (the paper's), in every network fxr trains and
// in their ONNX graphs.
inline constexpr double kLeakySlope = 0.01;

// Throws fxr::Error for anything but none, conv, full.
Variant parse_variant(const std::string& name);
std::string variant_name(Variant v);

// What turns the last layer into weights. Sigmoid: (0,1), its bias starting at
// the logit of each target's training mean; linear: unbounded while
// training, clamped to [0,1] when predicting (so an inactive target reads
// exactly 0, as the Reasonable Array and the ARKit outputs expect).
enum class Output { Sigmoid, Linear };
Output parse_output(const std::string& name);
std::string output_name(Output o);

// The architecture's sizes and fxr's two additions to the paper's networks.
struct NetworkSizes {
  int conv1 = 32, conv2 = 32, kernel = 3;  // per-region 1D-conv channels and width
  int hidden = 64;                         // region and group vectors
  int head_hidden = 32;                    // per-target head (full)
  int mlp_hidden = 256;                    // the shared MLP (none, conv)
  // conv and full: a vector of this size from all 68 points (a two-layer
  // MLP) joins every head's input (full) or the shared MLP's (conv). Region
  // points alone cannot tell a turned head from an expression; 0: the paper's
  // networks.
  int context = 128;
  // Mirror-equivariant: the output is the mean of the network on the face
  // and, left and right swapped back, on its mirror image (needs a symmetric
  // alignment template). As if trained on mirrored copies too, and averaged.
  bool symmetric = true;
};

}  // namespace fxr::train
