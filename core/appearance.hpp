#pragma once
// What each vertex is made of. ICT ships flat grey materials and no eyebrows, so
// lips, brows and pupils are painted here from the landmark geometry: a face
// detector made for photos needs them to find and read the face.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/character.hpp"

namespace fxr {

enum class Material : uint8_t {
  Skin, Lips, Brow, MouthInterior, Gums, Teeth, Sclera, Iris, Pupil, Lashes, Hidden,
  Count
};

const char* material_name(Material m);
// What a part is made of by its name (face, head_neck and skin* are skin;
// before lips and brows are painted on them).
Material part_material(const std::string& part);

// Linear-RGB albedo and a specular strength per material.
struct Palette {
  std::array<Vec3, static_cast<size_t>(Material::Count)> albedo{};
  std::array<float, static_cast<size_t>(Material::Count)> specular{};
  Vec3& operator[](Material m) { return albedo[static_cast<size_t>(m)]; }
  const Vec3& operator[](Material m) const { return albedo[static_cast<size_t>(m)]; }
};

Palette default_palette();

struct Appearance {
  std::vector<Material> material;  // per vertex
  std::vector<float> skin_mix;     // per vertex: 0 = own material, 1 = skin (soft edges)
};

// Classifies every vertex of the character from its parts and landmarks.
Appearance compute_appearance(const Character& c);

// Per-vertex albedo for a palette (skin tone already chosen).
std::vector<Vec3> vertex_albedo(const Appearance& a, const Palette& p);
std::vector<float> vertex_specular(const Appearance& a, const Palette& p);

// How much of a pixel each lash vertex covers: lashes are strands, dense
// where they root on the lid and sparse at their tips, the lower ones sparser
// than the upper (a solid strip reads as heavy eyeliner). Stacked strips of
// one lid each cover what leaves the lid its total when blended one over
// another. 1 off the lashes.
std::vector<float> lash_cover(const Character& c, const Appearance& a);

}  // namespace fxr
