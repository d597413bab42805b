#include "core/appearance.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace fxr {
namespace {

using Vec2 = Eigen::Vector2f;

float smoothstep(float e0, float e1, float x) {
  const float t = std::clamp((x - e0) / (e1 - e0), 0.0f, 1.0f);
  return t * t * (3 - 2 * t);
}

// Distance from p to segment ab, and the segment parameter of the closest point.
std::pair<float, float> segment_distance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const float t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0f, 1.0f);
  return {(a + t * ab - p).norm(), t};
}

bool inside_polygon(const Vec2& p, const std::vector<Vec2>& poly) {
  bool in = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    if ((poly[i].y() > p.y()) != (poly[j].y() > p.y()) &&
        p.x() < (poly[j].x() - poly[i].x()) * (p.y() - poly[i].y()) /
                        (poly[j].y() - poly[i].y()) + poly[i].x()) {
      in = !in;
    }
  }
  return in;
}

}  // namespace

Material part_material(const std::string& part) {
  if (part == "face" || part == "head_neck" || part.starts_with("skin")) return Material::Skin;
  if (part == "brows") return Material::Brow;  // an imported head's brow cards or mesh
  if (part == "mouth_socket" || part.starts_with("eye_socket")) return Material::MouthInterior;
  if (part == "gums_tongue") return Material::Gums;
  if (part == "teeth") return Material::Teeth;
  if (part.starts_with("sclera")) return Material::Sclera;
  if (part.starts_with("iris")) return Material::Iris;
  if (part.starts_with("eyelashes")) return Material::Lashes;
  return Material::Hidden;  // lacrimal fluid, eye blend, eye occlusion: shading helpers
}

const char* material_name(Material m) {
  static const char* names[] = {"skin", "lips", "brow", "mouth_interior", "gums", "teeth",
                                "sclera", "iris", "pupil", "lashes", "hidden"};
  return names[static_cast<size_t>(m)];
}

Palette default_palette() {
  Palette p;
  p[Material::Skin] = {0.58f, 0.36f, 0.27f};
  p[Material::Lips] = {0.42f, 0.14f, 0.13f};
  p[Material::Brow] = {0.045f, 0.03f, 0.02f};
  p[Material::MouthInterior] = {0.10f, 0.02f, 0.02f};
  p[Material::Gums] = {0.40f, 0.10f, 0.10f};
  p[Material::Teeth] = {0.70f, 0.66f, 0.58f};
  p[Material::Sclera] = {0.72f, 0.68f, 0.65f};
  p[Material::Iris] = {0.10f, 0.05f, 0.025f};
  p[Material::Pupil] = {0.01f, 0.01f, 0.01f};
  p[Material::Lashes] = {0.02f, 0.015f, 0.01f};
  p[Material::Hidden] = {0.0f, 0.0f, 0.0f};
  p.specular.fill(0.02f);
  p.specular[static_cast<size_t>(Material::Lips)] = 0.08f;
  p.specular[static_cast<size_t>(Material::Sclera)] = 0.25f;
  p.specular[static_cast<size_t>(Material::Iris)] = 0.3f;
  p.specular[static_cast<size_t>(Material::Pupil)] = 0.3f;
  p.specular[static_cast<size_t>(Material::Teeth)] = 0.15f;
  p.specular[static_cast<size_t>(Material::Lashes)] = 0.0f;
  return p;
}

Appearance compute_appearance(const Character& c) {
  const size_t n = c.vertex_count();
  Appearance a;
  a.material.resize(n);
  a.skin_mix.assign(n, 0.0f);
  for (const auto& part : c.parts) {
    const Material m = part_material(part.name);
    std::fill_n(a.material.begin() + part.first, part.count, m);
  }
  const std::vector<Vec3> normals = vertex_normals(c.neutral, c.triangles);
  auto lm = [&](int i) -> Vec2 { return c.neutral[c.landmarks[static_cast<size_t>(i)]].head<2>(); };
  auto lm_z = [&](int i) { return c.neutral[c.landmarks[static_cast<size_t>(i)]].z(); };

  // Lips: inside the outer lip contour (48-59) seen from the front, on the front
  // of the face; a 1.5 mm feather avoids a hard painted edge.
  std::vector<Vec2> lip_poly;
  for (int i = 48; i < 60; ++i) lip_poly.push_back(lm(i));
  const float lip_z_min = lm_z(48) - 0.012f;
  constexpr float kLipFeather = 0.0015f;
  // Brows: bands along 17-21 and 22-26, thick at the inner end, slightly below
  // the landmark line (the landmarks follow the upper half of the brow).
  constexpr float kBrowInner = 0.0052f, kBrowOuter = 0.0028f, kBrowDrop = 0.0018f;
  const VertexRange* face = c.find_part("face");
  for (uint32_t v = face ? face->first : 0; face && v < face->first + face->count; ++v) {
    const Vec2 p = c.neutral[v].head<2>();
    if (c.neutral[v].z() > lip_z_min && normals[v].z() > -0.2f) {
      float d = 1e9f;
      for (size_t i = 0; i < lip_poly.size(); ++i) {
        d = std::min(d, segment_distance(p, lip_poly[i], lip_poly[(i + 1) % lip_poly.size()]).first);
      }
      const bool in = inside_polygon(p, lip_poly);
      if (in || d < kLipFeather) {
        a.material[v] = Material::Lips;
        a.skin_mix[v] = in ? 0.5f * (1 - smoothstep(0, kLipFeather, d)) : 0.5f + 0.5f * smoothstep(0, kLipFeather, d);
        continue;
      }
    }
    if (normals[v].z() < 0.25f) continue;
    for (int brow = 0; brow < 2; ++brow) {
      // Ordered outer -> inner so the parameter tells the thickness.
      std::vector<Vec2> line;
      if (brow == 0) {
        for (int i = 17; i <= 21; ++i) line.push_back(lm(i));
      } else {
        for (int i = 26; i >= 22; --i) line.push_back(lm(i));
      }
      float best = 1e9f, best_t = 0;
      for (size_t i = 0; i + 1 < line.size(); ++i) {
        const auto [d, t] = segment_distance(p + Vec2(0, kBrowDrop), line[i], line[i + 1]);
        if (d < best) {
          best = d;
          best_t = (static_cast<float>(i) + t) / static_cast<float>(line.size() - 1);
        }
      }
      const float half = kBrowOuter + (kBrowInner - kBrowOuter) * best_t;
      if (best < half) {
        a.material[v] = Material::Brow;
        a.skin_mix[v] = smoothstep(0.55f * half, half, best);
      }
    }
  }

  // Eyes (ICT follows Unreal's digital-human eye): the sclera mesh is the outer
  // shell and its front cap is the clear cornea; the iris mesh is an inner
  // shell whose front cap is the iris with the pupil at its centre. The optical
  // axis runs from the eyeball centre to the cornea apex.
  constexpr float kLimbusDeg = 26.0f, kPupilDeg = 9.0f;
  const char* sclera_parts[2] = {"sclera_left", "sclera_right"};
  const char* iris_parts[2] = {"iris_left", "iris_right"};
  for (int s = 0; s < 2; ++s) {
    const VertexRange* sclera = c.find_part(sclera_parts[s]);
    const VertexRange* iris = c.find_part(iris_parts[s]);
    if (!sclera) continue;
    const Vec3 centre = c.eyes[static_cast<size_t>(s)].centre;
    Vec3 apex = centre;
    for (uint32_t v = sclera->first; v < sclera->first + sclera->count; ++v) {
      if ((c.neutral[v] - centre).norm() > (apex - centre).norm()) apex = c.neutral[v];
    }
    // A plain sphere (an imported eyeball without an iris mesh) may have no
    // cornea bulge to find the front by: it looks along +Z.
    const bool bulge = iris || (apex - centre).norm() > 1.03f * c.eyes[static_cast<size_t>(s)].radius;
    const Vec3 axis = bulge ? Vec3((apex - centre).normalized()) : Vec3(0, 0, 1);
    auto angle_deg = [&](uint32_t v) {
      const Vec3 d = (c.neutral[v] - centre).normalized();
      return std::acos(std::clamp(d.dot(axis), -1.0f, 1.0f)) * 57.29578f;
    };
    if (!iris) {
      // One eyeball mesh: its front cap is painted as the iris and pupil.
      for (uint32_t v = sclera->first; v < sclera->first + sclera->count; ++v) {
        const float ang = angle_deg(v);
        if (ang < kLimbusDeg - 8) a.material[v] = ang < kPupilDeg - 3 ? Material::Pupil : Material::Iris;
      }
      continue;
    }
    for (uint32_t v = sclera->first; v < sclera->first + sclera->count; ++v) {
      if (angle_deg(v) < kLimbusDeg) a.material[v] = Material::Hidden;  // cornea: clear
    }
    for (uint32_t v = iris->first; v < iris->first + iris->count; ++v) {
      const float ang = angle_deg(v);
      a.material[v] = ang < kPupilDeg ? Material::Pupil : ang < kLimbusDeg + 2 ? Material::Iris : Material::Sclera;
    }
  }
  return a;
}

std::vector<Vec3> vertex_albedo(const Appearance& a, const Palette& p) {
  std::vector<Vec3> out(a.material.size());
  for (size_t v = 0; v < out.size(); ++v) {
    const float m = a.skin_mix[v];
    out[v] = (1 - m) * p[a.material[v]] + m * p[Material::Skin];
  }
  return out;
}

std::vector<float> vertex_specular(const Appearance& a, const Palette& p) {
  std::vector<float> out(a.material.size());
  for (size_t v = 0; v < out.size(); ++v) {
    const float m = a.skin_mix[v];
    out[v] = (1 - m) * p.specular[static_cast<size_t>(a.material[v])] +
             m * p.specular[static_cast<size_t>(Material::Skin)];
  }
  return out;
}

// A vertex's place along its lash is its distance from the lid's skin over
// the farthest of its strip (a connected piece of the lashes part); upper or
// lower, by the strip's centre against its eye's.
std::vector<float> lash_cover(const Character& c, const Appearance& a) {
  const size_t n = c.vertex_count();
  std::vector<float> cover(n, 1.0f);
  std::vector<uint32_t> lash, skin;
  auto near_an_eye = [&](const Vec3& p) {
    return std::any_of(c.eyes.begin(), c.eyes.end(), [&](const Eyeball& e) {
      return e.radius <= 0 || (p - e.centre).norm() < 3 * e.radius;
    });
  };
  for (uint32_t v = 0; v < n; ++v) {
    if (a.material[v] == Material::Lashes) lash.push_back(v);
    else if (a.material[v] == Material::Skin && near_an_eye(c.neutral[v])) skin.push_back(v);
  }
  if (lash.empty() || skin.empty()) return cover;
  std::vector<float> from_lid(n, 0.0f);
  for (uint32_t v : lash) {
    float best = std::numeric_limits<float>::infinity();
    for (uint32_t k : skin) best = std::min(best, (c.neutral[v] - c.neutral[k]).squaredNorm());
    from_lid[v] = std::sqrt(best);
  }
  // Strips: union-find over the lashes' triangles.
  std::vector<uint32_t> root(n);
  for (uint32_t v = 0; v < n; ++v) root[v] = v;
  auto find = [&](uint32_t v) {
    while (root[v] != v) v = root[v] = root[root[v]];
    return v;
  };
  for (const Triangle& t : c.triangles) {
    if (a.material[t[0]] != Material::Lashes) continue;
    root[find(t[1])] = find(t[0]);
    root[find(t[2])] = find(t[0]);
  }
  struct Strip { float length = 0; Vec3 sum = Vec3::Zero(); int count = 0; int eye = 0; bool upper = true; };
  std::unordered_map<uint32_t, Strip> strips;
  for (uint32_t v : lash) {
    Strip& s = strips[find(v)];
    s.length = std::max(s.length, from_lid[v]);
    s.sum += c.neutral[v];
    ++s.count;
  }
  // A lid may carry several strips one over another (ICT: three): each then
  // covers what leaves the lid's total cover as wanted.
  std::array<std::array<int, 2>, 2> layers{};
  for (auto& [r, s] : strips) {
    const Vec3 centre = s.sum / float(s.count);
    s.eye = (centre - c.eyes[0].centre).squaredNorm() < (centre - c.eyes[1].centre).squaredNorm() ? 0 : 1;
    s.upper = centre.y() >= c.eyes[size_t(s.eye)].centre.y();
    ++layers[size_t(s.eye)][s.upper ? 1 : 0];
  }
  for (uint32_t v : lash) {
    const Strip& s = strips[find(v)];
    const float along = s.length > 0 ? from_lid[v] / s.length : 0.0f;
    // The lid's total: upper 0.97 at the root to 0.5 at the tips, lower 0.3 to 0.05.
    const float total = s.upper ? 0.97f - 0.47f * along : 0.3f - 0.25f * along;
    const int k = layers[size_t(s.eye)][s.upper ? 1 : 0];
    cover[v] = 1.0f - std::pow(1.0f - total, 1.0f / float(k));
  }
  return cover;
}

}  // namespace fxr
