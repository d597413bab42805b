#include "core/character.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <charconv>
#include <cmath>

#include "core/error.hpp"
#include "core/text.hpp"

namespace fxr {

std::optional<size_t> Character::find_target(std::string_view name) const {
  for (size_t k = 0; k < targets.size(); ++k) {
    if (targets[k].name == name) return k;
  }
  return std::nullopt;
}

const VertexRange* Character::find_part(std::string_view name) const {
  for (const auto& p : parts) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

const VertexRange& Character::part_of(uint32_t v) const {
  for (const auto& p : parts) {
    if (p.contains(v)) return p;
  }
  throw Error("vertex " + std::to_string(v) + " belongs to no part");
}

void Character::validate() const {
  const auto n = static_cast<uint32_t>(neutral.size());
  if (n == 0) throw Error("character has no vertices");
  if (triangles.empty()) throw Error("character has no triangles");
  for (const auto& t : triangles) {
    for (uint32_t v : t) {
      if (v >= n) throw Error("triangle refers to vertex " + std::to_string(v) +
                              " of " + std::to_string(n));
    }
  }
  if (targets.empty()) throw Error("character has no morph targets (blendshapes)");
  for (const auto& t : targets) {
    if (t.indices.size() != t.deltas.size()) {
      throw Error("target " + t.name + ": index and delta counts differ");
    }
    for (size_t i = 0; i < t.indices.size(); ++i) {
      if (t.indices[i] >= n || (i > 0 && t.indices[i] <= t.indices[i - 1])) {
        throw Error("target " + t.name + ": vertex ids not ascending within the mesh");
      }
    }
  }
  auto check = [&](uint32_t v, const char* what) {
    if (v >= n) throw Error(std::string(what) + " vertex id out of range");
  };
  for (uint32_t v : landmarks) check(v, "landmark");
  for (uint32_t v : jaw_right_substitutes) check(v, "jaw substitute");
  for (uint32_t v : jaw_left_substitutes) check(v, "jaw substitute");
  if (!uvs.empty() && uvs.size() != n) throw Error("texture coordinates are not one per vertex");
  for (const auto& t : textures) {
    if (t.bytes.empty() || (t.mime != "image/png" && t.mime != "image/jpeg")) {
      throw Error("a texture is empty or neither PNG nor JPEG");
    }
  }
  for (const auto& p : parts) {
    if (p.first + p.count > n) throw Error("part " + p.name + " exceeds the mesh");
    for (const int t : {p.base_color_texture, p.normal_texture}) {
      if (t < -1 || t >= static_cast<int>(textures.size())) throw Error("part " + p.name + " names a missing texture");
      if (t >= 0 && uvs.empty()) throw Error("part " + p.name + " is textured but the mesh has no texture coordinates");
    }
  }
  for (const auto& mode : identity_modes) {
    if (mode.size() != n) throw Error("an identity mode's size differs from the mesh");
  }
}

std::vector<size_t> target_indices(const Character& c, const std::vector<std::string>& names,
                                   const std::string& whose) {
  std::vector<size_t> out;
  out.reserve(names.size());
  for (const auto& n : names) {
    const auto k = c.find_target(n);
    if (!k) {
      throw Error("the " + whose + "'s blendshape '" + n + "' is not in the character (" + c.identity + "): " +
                  whose + " and character must share one blendshape set");
    }
    out.push_back(*k);
  }
  return out;
}

const std::vector<std::string>& known_target_names() {
  static const std::vector<std::string> names = {
      "browDownLeft", "browDownRight", "browInnerUp", "browInnerUpLeft", "browInnerUpRight", "browOuterUpLeft",
      "browOuterUpRight", "cheekPuff", "cheekPuffLeft", "cheekPuffRight", "cheekSquintLeft", "cheekSquintRight",
      "eyeBlinkLeft", "eyeBlinkRight", "eyeLookDownLeft", "eyeLookDownRight", "eyeLookInLeft", "eyeLookInRight",
      "eyeLookOutLeft", "eyeLookOutRight", "eyeLookUpLeft", "eyeLookUpRight", "eyeSquintLeft", "eyeSquintRight",
      "eyeWideLeft", "eyeWideRight", "jawForward", "jawLeft", "jawOpen", "jawRight", "mouthClose",
      "mouthDimpleLeft", "mouthDimpleRight", "mouthFrownLeft", "mouthFrownRight", "mouthFunnel", "mouthLeft",
      "mouthLowerDownLeft", "mouthLowerDownRight", "mouthPressLeft", "mouthPressRight", "mouthPucker",
      "mouthRight", "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthSmileLeft",
      "mouthSmileRight", "mouthStretchLeft", "mouthStretchRight", "mouthUpperUpLeft", "mouthUpperUpRight",
      "noseSneerLeft", "noseSneerRight", "tongueOut"};
  return names;
}

bool is_known_target_name(const std::string& name) {
  const auto& known = known_target_names();
  return std::find(known.begin(), known.end(), name) != known.end();
}

std::string single_of_side(const std::string& name) {
  for (const char* single : {"browInnerUp", "cheekPuff"}) {
    const std::string s = single;
    if (name == s + "Left" || name == s + "Right") return s;
  }
  return "";
}

DriveMap drive_map(const Character& c, const std::vector<std::string>& names) {
  DriveMap m;
  m.from.resize(c.targets.size());
  std::vector<bool> used(names.size(), false);
  auto take = [&](size_t k, const std::string& name, float factor) {
    const auto i = index_of(names, name);
    if (!i) return false;
    m.from[k].emplace_back(*i, factor);
    used[*i] = true;
    return true;
  };
  for (size_t k = 0; k < c.targets.size(); ++k) {
    const std::string& n = c.targets[k].name;
    if (take(k, n, 1.0f)) continue;
    if (single_of_side(n + "Left") == n) {
      if (index_of(names, n + "Left") && index_of(names, n + "Right")) {
        take(k, n + "Left", 0.5f);
        take(k, n + "Right", 0.5f);
      }
    } else if (const std::string single = single_of_side(n); !single.empty()) {
      take(k, single, 1.0f);
    }
  }
  for (size_t i = 0; i < names.size(); ++i) {
    if (!used[i]) m.dropped.push_back(names[i]);
  }
  return m;
}

Weights drive(const DriveMap& m, const float* weights) {
  Weights out;
  for (size_t k = 0; k < m.from.size(); ++k) {
    float w = 0;
    for (const auto& [i, f] : m.from[k]) w += f * weights[i];
    if (w > 0) out.emplace_back(k, w);
  }
  return out;
}

std::optional<size_t> index_of(const std::vector<std::string>& names, const std::string& name) {
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) return std::nullopt;
  return static_cast<size_t>(it - names.begin());
}

Weights sparse_weights(const float* w, size_t n, const std::vector<size_t>& target) {
  Weights out;
  for (size_t k = 0; k < n; ++k) {
    if (w[k] > 0) out.emplace_back(target.empty() ? k : target[k], w[k]);
  }
  return out;
}

Weights parse_weights(const Character& c, std::string_view text) {
  Weights out;
  for (const std::string& item : split_commas(text)) {
    const size_t eq = item.find('=');
    if (eq == std::string_view::npos) {
      throw Error("--weights: '" + item + "' is not NAME=VALUE");
    }
    const std::string name(item.substr(0, eq));
    const std::string_view value = std::string_view(item).substr(eq + 1);
    const auto k = c.find_target(name);
    if (!k) throw Error("--weights: unknown blendshape '" + name + "'");
    float w = 0;
    const auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), w);
    if (ec != std::errc() || ptr != value.data() + value.size() || !std::isfinite(w)) {
      throw Error("--weights: '" + std::string(value) + "' for " + name + " is not a number");
    }
    if (w < 0.0f || w > 1.0f) {
      throw Error("--weights: " + name + "=" + std::string(value) + " is outside [0,1]");
    }
    bool replaced = false;
    for (auto& [idx, weight] : out) {
      if (idx == *k) {
        weight = w;
        replaced = true;
      }
    }
    if (!replaced) out.emplace_back(*k, w);
  }
  return out;
}

void deform(const Character& c, const Weights& w, std::vector<Vec3>& positions) {
  deform(c, c.neutral, w, positions);
}

void deform(const Character& c, std::span<const Vec3> neutral, const Weights& w, std::vector<Vec3>& positions) {
  positions.assign(neutral.begin(), neutral.end());
  for (const auto& [k, weight] : w) {
    if (weight == 0.0f) continue;  // keeps weight 0 bit-exact with the neutral
    const SparseTarget& t = c.targets.at(k);
    for (size_t i = 0; i < t.indices.size(); ++i) {
      positions[t.indices[i]] += weight * t.deltas[i];
    }
  }
}

std::vector<Vec3> identity_face(const Character& c, std::span<const double> coefficients) {
  if (c.identity_modes.empty()) {
    throw Error("the character has no identity modes (import it without --no-identity-modes)");
  }
  if (coefficients.size() != c.identity_modes.size()) throw Error("identity coefficient count differs from the modes");
  std::vector<Vec3> out = c.neutral;
  for (size_t i = 0; i < coefficients.size(); ++i) {
    const double own = i < c.identity_coefficients.size() ? c.identity_coefficients[i] : 0.0;
    const float d = static_cast<float>(coefficients[i] - own);
    if (d == 0.0f) continue;
    const auto& mode = c.identity_modes[i];
    for (size_t v = 0; v < out.size(); ++v) out[v] += d * mode[v];
  }
  return out;
}

std::array<Eyeball, 2> fit_eyes(const Character& c, std::span<const Vec3> neutral) {
  std::array<Eyeball, 2> eyes = c.eyes;
  const char* sclera[2] = {"sclera_left", "sclera_right"};
  for (size_t s = 0; s < 2; ++s) {
    if (const VertexRange* r = c.find_part(sclera[s])) eyes[s] = fit_sphere(neutral.subspan(r->first, r->count));
  }
  return eyes;
}

Vec3 head_centre_of(const std::array<Eyeball, 2>& eyes) {
  // Between the ears, at the height of the eyes' lower edge and 9 cm behind
  // their centres, roughly where the skull turns on the spine.
  return 0.5f * (eyes[0].centre + eyes[1].centre) + Vec3(0.0f, -0.02f, -0.09f);
}

Eyeball fit_sphere(std::span<const Vec3> points) {
  // |p|^2 = 2 c.p + (r^2 - |c|^2): linear in (c, d).
  Eigen::MatrixXd a(points.size(), 4);
  Eigen::VectorXd b(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = points[i].cast<double>();
    a.row(static_cast<Eigen::Index>(i)) << 2 * p.x(), 2 * p.y(), 2 * p.z(), 1.0;
    b(static_cast<Eigen::Index>(i)) = p.squaredNorm();
  }
  const Eigen::Vector4d x = a.colPivHouseholderQr().solve(b);
  Eyeball e;
  e.centre = x.head<3>().cast<float>();
  e.radius = static_cast<float>(std::sqrt(x(3) + x.head<3>().squaredNorm()));
  return e;
}

std::vector<Vec3> vertex_normals(std::span<const Vec3> positions,
                                 std::span<const Triangle> triangles) {
  std::vector<Vec3> n(positions.size(), Vec3::Zero());
  for (const auto& t : triangles) {
    const Vec3 fn = (positions[t[1]] - positions[t[0]]).cross(positions[t[2]] - positions[t[0]]);
    for (uint32_t v : t) n[v] += fn;
  }
  for (auto& v : n) {
    const float len = v.norm();
    v = len > 0 ? Vec3(v / len) : Vec3(0, 0, 1);
  }
  return n;
}

}  // namespace fxr
