#pragma once
// The Reasonable Array: which blendshape pairs may be active together, plus
// dependency rules (weight(a) <= weight(b)). Loaded from YAML by name.
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "core/character.hpp"

namespace fxr::datagen {

class ReasonableArray {
 public:
  // Everything allowed, no dependencies.
  explicit ReasonableArray(size_t targets = 0);
  // Throws fxr::Error naming the file and the unknown name or bad entry.
  static ReasonableArray load(const std::filesystem::path& file, const Character& c);
  // The same by blendshape names (a trained model knows only its names).
  static ReasonableArray load(const std::filesystem::path& file, const std::vector<std::string>& names);

  size_t size() const { return n_; }
  bool allowed(size_t a, size_t b) const { return allowed_[a * n_ + b] != 0; }
  void forbid(size_t a, size_t b);
  // weight(dependent) <= weight(required)
  const std::vector<std::pair<size_t, size_t>>& requires_rules() const { return requires_; }
  void add_requirement(size_t dependent, size_t required);
  size_t forbidden_pairs() const;

  // The largest set of mutually allowed targets found (greedy, several orders):
  // a lower bound on how many can be active together.
  size_t max_compatible(uint64_t seed = 1) const;

  // Zeroes the smaller weight of every unreasonable active pair (inference
  // post-processing, the paper's rule); ties zero the later target.
  void apply(std::vector<float>& weights) const;

 private:
  size_t n_;
  std::vector<uint8_t> allowed_;
  std::vector<std::pair<size_t, size_t>> requires_;
};

}  // namespace fxr::datagen
