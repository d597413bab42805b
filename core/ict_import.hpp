#pragma once
// Builds a Character from ICT-FaceKit: a clone directory (or its FaceXModel/
// folder) or the release archive (.tar.xz), read without unpacking to disk.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/character.hpp"

namespace fxr {

inline constexpr int kIctIdentityModes = 100;

// Which face to build: neutral (the generic mean), one identity mode at
// coefficient 1, random coefficients c_i ~ N(0, sigma) from a seed, or the
// `identity_coefficients` of an ICT coefficient JSON file.
struct IdentitySpec {
  enum class Kind { Neutral, Mode, Random, File } kind = Kind::Neutral;
  int mode = 0;
  uint64_t seed = 0;
  double sigma = 1.0;
  std::filesystem::path file;
};

// Parses "neutral", "N" (0-99), "random:SEED" or a path to a .json file.
// Throws fxr::Error for a mode outside 0-99, a seed that is not a non-negative
// integer, or anything else; a .json path is not opened here.
IdentitySpec parse_identity(const std::string& text, double sigma = 1.0);

// The coefficients a spec stands for (empty for neutral, else exactly 100;
// random ones are fixed by seed and sigma). Throws fxr::Error when the file is
// unreadable, lacks `identity_coefficients` or has fewer than 100 (extra ones
// are dropped).
std::vector<double> identity_coefficients(const IdentitySpec& spec);

// ICT expression name -> fxr/ARKit name: "eyeBlink_L" -> "eyeBlinkLeft".
std::string arkit_name(const std::string& ict_name);

// Reads the ICT model; throws fxr::Error naming the missing or corrupt file.
// `with_modes` also keeps the 100 identity modes (datagen draws new faces).
// Ensures: the result has passed Character::validate().
Character import_ict(const std::filesystem::path& source, const IdentitySpec& identity,
                     bool with_modes = false);

}  // namespace fxr
