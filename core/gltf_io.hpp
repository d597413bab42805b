#pragma once
// The character file: glTF 2.0 binary. One mesh, one primitive per part (all
// sharing one vertex array, so vertex ids stay ICT's), sparse morph targets
// named in mesh.extras.targetNames, and mesh.extras.fxr with the rig facts
// (landmarks, jaw substitutes, parts, eyeballs, head centre, identity).
#include <filesystem>
#include <string>

#include "core/character.hpp"

namespace fxr {

inline constexpr int kCharacterFormatVersion = 1;

// Serialises to GLB bytes (deterministic: same character, same bytes).
std::string character_to_glb(const Character& c);
// Writes atomically.
void save_character(const Character& c, const std::filesystem::path& path);
// Throws fxr::Error naming the file and what is wrong (not glTF, no morph
// targets, no fxr extras, ...).
Character load_character(const std::filesystem::path& path);

}  // namespace fxr
