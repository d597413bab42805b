#pragma once
// Identity variation for a character without ICT's identity modes: twelve
// smooth geometric deformations of its neutral face, placed by its landmarks,
// each at coefficient 1 about one standard deviation of how people differ
// (face and jaw width, lower-face height, eye spacing and height, nose
// length, mouth width, lip thickness, brow height, chin length, face depth,
// cheeks). Stored as the character's identity modes, datagen draws faces
// from them exactly as from ICT's (identity.sigma, identity.every): the
// network then meets more than one face, as real footage will show it.
#include <vector>

#include "core/character.hpp"

namespace fxr::rig {

inline constexpr int kGeometricIdentityModes = 12;

// Requires: the landmarks placed. Ensures: kGeometricIdentityModes dense
// displacement fields of c.vertex_count() each, smooth in space (an eyeball
// moves with its lids, the teeth with the mouth).
std::vector<std::vector<Vec3>> geometric_identity_modes(const Character& c);

}  // namespace fxr::rig
