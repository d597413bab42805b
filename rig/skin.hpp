#pragma once
// A painted skin for a character that has no textures (ICT ships none): a
// base colour texture and a normal map for its skin parts, generated from
// its own painted colours (skin, lips, brows) with what a face's skin has
// and a flat colour has not: mottled colour, redness about the nose and
// cheeks, hair-like brows, pores and fine relief. Seeded: same character
// and options, same bytes.
#include <cstdint>

#include "core/character.hpp"

namespace fxr::rig {

struct SkinOptions {
  uint64_t seed = 1;
  int width = 2048, height = 1024;  // texels: around the head, and from its top to the neck
  float mottling = 0.12f;           // relative albedo variation over ~2 cm and ~6 mm
  float redness = 0.10f;            // about the nose tip and the cheeks
  float pores = 0.05f;              // relative albedo variation at ~0.5 mm
  float strands = 0.6f;             // relative albedo variation of the brows' hair-like strands
  float relief = 0.35f;             // normal map strength (pores and fine folds)
};

// The character with its skin parts (face, head_neck, skin*) textured
// through texture coordinates projected about the head's vertical axis (the
// seam at the back of the head). Requires: landmarks placed. Throws
// fxr::Error when the character already has textures or no skin part, or for
// a texture size outside 64-8192.
Character with_painted_skin(const Character& c, const SkinOptions& o);

}  // namespace fxr::rig
