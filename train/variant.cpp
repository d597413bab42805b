#include "train/variant.hpp"

#include "core/error.hpp"

namespace fxr::train {

Variant parse_variant(const std::string& name) {
  if (name == "none") return Variant::None;
  if (name == "conv") return Variant::Conv;
  if (name == "full") return Variant::Full;
  throw Error("unknown network variant '" + name + "' (none, conv or full)");
}

Output parse_output(const std::string& name) {
  if (name == "sigmoid") return Output::Sigmoid;
  if (name == "linear") return Output::Linear;
  throw Error("unknown network output '" + name + "' (sigmoid or linear)");
}

std::string output_name(Output o) { return o == Output::Sigmoid ? "sigmoid" : "linear"; }

std::string variant_name(Variant v) {
  switch (v) {
    case Variant::None: return "none";
    case Variant::Conv: return "conv";
    case Variant::Full: return "full";
  }
  return "?";
}

}  // namespace fxr::train
