#include "datagen/reasonable.hpp"

#include <algorithm>
#include <map>
#include <numeric>

#include "core/error.hpp"
#include "core/random.hpp"
#include "core/resources.hpp"
#include "core/yaml_util.hpp"

namespace fxr::datagen {

ReasonableArray::ReasonableArray(size_t targets) : n_(targets), allowed_(targets * targets, 1) {}

void ReasonableArray::forbid(size_t a, size_t b) {
  allowed_[a * n_ + b] = 0;
  allowed_[b * n_ + a] = 0;
}

void ReasonableArray::add_requirement(size_t dependent, size_t required) {
  requires_.emplace_back(dependent, required);
}

size_t ReasonableArray::forbidden_pairs() const {
  size_t n = 0;
  for (size_t a = 0; a < n_; ++a)
    for (size_t b = a + 1; b < n_; ++b) n += !allowed(a, b);
  return n;
}

ReasonableArray ReasonableArray::load(const std::filesystem::path& file, const Character& c) {
  std::vector<std::string> names;
  for (const auto& t : c.targets) names.push_back(t.name);
  return load(file, names);
}

ReasonableArray ReasonableArray::load(const std::filesystem::path& file, const std::vector<std::string>& names) {
  YamlMap root = YamlMap::load(resource_path(file));
  ReasonableArray r(names.size());
  const std::string where = file.filename().string();
  // A rule naming an ARKit shape the character lacks does not apply to it
  // (another character's blendshape set); any other unknown name is an error.
  constexpr size_t kAbsent = static_cast<size_t>(-1);
  auto index = [&](const std::string& name, const std::string& ctx) {
    const auto it = std::find(names.begin(), names.end(), name);
    if (it != names.end()) return static_cast<size_t>(it - names.begin());
    if (is_known_target_name(name)) return kAbsent;
    throw Error(where + ": " + ctx + ": '" + name + "' is not a blendshape of the character");
  };
  std::vector<std::vector<std::string>> pairs, groups;
  root.get("exclusive_pairs", pairs);
  root.get("exclusive_groups", groups);
  for (size_t i = 0; i < pairs.size(); ++i) {
    const std::string ctx = "exclusive_pairs[" + std::to_string(i) + "]";
    if (pairs[i].size() != 2) throw Error(where + ": " + ctx + ": a pair needs exactly two names");
    const size_t a = index(pairs[i][0], ctx), b = index(pairs[i][1], ctx);
    if (pairs[i][0] == pairs[i][1]) throw Error(where + ": " + ctx + ": a target cannot exclude itself");
    if (a != kAbsent && b != kAbsent) r.forbid(a, b);
  }
  for (size_t i = 0; i < groups.size(); ++i) {
    const std::string ctx = "exclusive_groups[" + std::to_string(i) + "]";
    if (groups[i].size() < 2) throw Error(where + ": " + ctx + ": a group needs two or more names");
    std::vector<size_t> ids;
    for (const auto& n : groups[i]) {
      if (const size_t k = index(n, ctx); k != kAbsent) ids.push_back(k);
    }
    for (size_t x = 0; x < ids.size(); ++x)
      for (size_t y = x + 1; y < ids.size(); ++y) r.forbid(ids[x], ids[y]);
  }
  std::map<std::string, std::string> req;
  root.get("requires", req);
  for (const auto& [dep, need] : req) {
    const size_t a = index(dep, "requires"), b = index(need, "requires");
    if (a == kAbsent || b == kAbsent) continue;
    if (!r.allowed(a, b)) {
      throw Error(where + ": requires: " + dep + " needs " + need + " but the pair is excluded");
    }
    r.add_requirement(a, b);
  }
  root.finish();
  return r;
}

size_t ReasonableArray::max_compatible(uint64_t seed) const {
  size_t best = 0;
  std::vector<size_t> order(n_);
  std::iota(order.begin(), order.end(), 0);
  Rng rng(seed);
  for (int trial = 0; trial < 64 && best < n_; ++trial) {
    std::vector<size_t> chosen;
    for (size_t k : order) {
      if (std::all_of(chosen.begin(), chosen.end(), [&](size_t c) { return allowed(c, k); })) chosen.push_back(k);
    }
    best = std::max(best, chosen.size());
    rng.shuffle(order);
  }
  return best;
}

void ReasonableArray::apply(std::vector<float>& w) const {
  for (size_t a = 0; a < n_; ++a) {
    for (size_t b = a + 1; b < n_; ++b) {
      if (allowed(a, b) || w[a] <= 0 || w[b] <= 0) continue;
      (w[a] < w[b] ? w[a] : w[b]) = 0.0f;
    }
  }
}

}  // namespace fxr::datagen
