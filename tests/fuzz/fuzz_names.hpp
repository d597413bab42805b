#pragma once
// The ICT character's blendshape names, which the regions and Reasonable Array
// files are checked against: the targets of the shipped configs/regions.yaml.
#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

namespace fxr::fuzz {

inline const std::vector<std::string>& ict_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const auto& t : YAML::LoadFile(FXR_CONFIGS_DIR "/regions.yaml")["targets"]) n.push_back(t.first.as<std::string>());
    return n;
  }();
  return names;
}

}  // namespace fxr::fuzz
