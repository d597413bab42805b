#pragma once
// The character file: glTF 2.0 binary. One mesh, one primitive per part (all
// sharing one vertex array, so vertex ids stay ICT's), sparse morph targets
// named in mesh.extras.targetNames, and mesh.extras.fxr with the rig facts
// (landmarks, jaw substitutes, parts, eyeballs, head centre, identity).
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/character.hpp"

namespace fxr {

inline constexpr int kCharacterFormatVersion = 1;

// An animation of the character: per key, every target's morph weight (in the
// character's order) and optionally the head's rotation about head_centre.
struct CharacterAnimation {
  std::vector<float> times;                  // seconds, ascending
  std::vector<float> weights;                // times.size() x targets
  std::vector<Eigen::Vector4f> rotations;    // empty, or one xyzw quaternion per key
};

// Serialises to GLB bytes (deterministic: same character, same bytes). With an
// animation the mesh node hangs under a "head_pivot" node at head_centre,
// which carries the rotation channel; the weights channel targets the mesh.
std::string character_to_glb(const Character& c, const CharacterAnimation* animation = nullptr);
// Writes atomically.
void save_character(const Character& c, const std::filesystem::path& path);
// Throws fxr::Error naming the file and what is wrong (not glTF, no morph
// targets, no fxr extras, ...).
Character load_character(const std::filesystem::path& path);

// How datasets and runs name the character they were made with:
// "<file name>#fnv1a=<hash of the file's bytes>".
std::string character_record(const std::filesystem::path& file);
// The hash part of a record ("" when it has none).
std::string record_hash(const std::string& record);
// The first folders[i]/<record's file name> whose bytes have the record's hash.
std::optional<std::filesystem::path> locate_character(const std::string& record,
                                                      const std::vector<std::filesystem::path>& folders);

}  // namespace fxr
