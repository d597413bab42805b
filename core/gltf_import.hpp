#pragma once
// Anyone's head as an fxr character: a glTF 2.0 / GLB / VRM file whose meshes
// carry morph targets. The meshes (or the ones --mesh names) become parts of
// one vertex array, node transforms and skins are applied at the pose the
// file stores, the scene is brought to fxr's conventions (metres, +Y up, the
// face along +Z, centred), and the morph targets are named the ARKit way
// (ICT's _L/_R, prefixes, VRM presets, or a user's map). Landmarks are not
// placed here: rig::place_landmarks finds them on renders of the result.
#include <filesystem>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/character.hpp"

namespace fxr {

// The fxr name a file's target name stands for ("" when none): case,
// separators and a "mesh." / "prefix_" before it do not matter, `_L`/`.R`
// suffixes read as Left/Right (ICT, Blender). "Mouth_Smile_L" -> "mouthSmileLeft".
std::string normalized_target_name(const std::string& name);

// A --names file: YAML map from the file's target name to an fxr name (any
// name: a rig's own target may be driven under its own name), or to "" /
// null to leave it out. Throws fxr::Error naming the file and the key.
std::map<std::string, std::string> load_name_map(const std::filesystem::path& file);

struct GltfImportOptions {
  std::vector<std::string> meshes;           // node or mesh names to keep (empty: every mesh with triangles)
  std::map<std::string, std::string> names;  // the file's target name -> fxr's ("" leaves it out)
};

// What the import did, for the user to check.
struct GltfImportReport {
  std::vector<std::string> parts;                            // "name <- node/mesh/material: N vertices"
  std::vector<std::pair<std::string, std::string>> driven;   // file's name -> fxr's
  std::vector<std::string> ignored;                          // the file's targets fxr leaves out
  std::vector<std::string> missing;                          // fxr's names the character lacks
  std::vector<std::string> notes;                            // units, facing, sides, skins
};

// Reads the file. The result has its parts, triangles, targets and (with eye
// meshes) eyeballs and head centre; landmarks and jaw substitutes are 0.
// Throws fxr::Error naming the file for what it cannot read: compressed
// meshes (Draco, meshopt, quantised: decompress with gltf-transform), no
// triangle mesh, no morph target fxr can name, a head far from a human's size.
Character import_gltf(const std::filesystem::path& file, const GltfImportOptions& options, GltfImportReport& report);

}  // namespace fxr
