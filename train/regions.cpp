#include "train/regions.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <map>
#include <set>

#include "core/atomic_file.hpp"
#include "core/character.hpp"
#include "core/error.hpp"

namespace fxr::train {
namespace {

std::string at(const std::string& where, const YAML::Node& n) {
  return where + " (line " + std::to_string(n.Mark().line + 1) + ")";
}

// The map of a parsed file (parse_region_map turns yaml-cpp's errors into one line).
RegionMap region_map_of(const YAML::Node& root, const std::string& name, const std::vector<std::string>& names) {
  for (const auto& kv : root) {
    const auto key = kv.first.as<std::string>();
    if (key != "regions" && key != "groups" && key != "targets") {
      throw Error(at(name + ": unknown key '" + key + "'", kv.first));
    }
  }
  RegionMap m;
  std::map<std::string, int> source_index;
  const YAML::Node regions = root["regions"];
  if (!regions || !regions.IsMap() || regions.size() == 0) throw Error(name + ": 'regions' must list at least one region");
  for (const auto& kv : regions) {
    Region r;
    r.name = kv.first.as<std::string>();
    const std::string where = name + ": regions." + r.name;
    try {
      r.points = kv.second.as<std::vector<int>>();
    } catch (const YAML::Exception&) {
      throw Error(at(where + ": expected a list of landmark indices", kv.second));
    }
    if (r.points.empty()) throw Error(at(where + ": no points", kv.second));
    std::set<int> seen;
    for (int p : r.points) {
      if (p < 0 || p >= 68) throw Error(at(where + ": landmark " + std::to_string(p) + " is not in 0..67", kv.second));
      if (!seen.insert(p).second) throw Error(at(where + ": landmark " + std::to_string(p) + " twice", kv.second));
    }
    if (!source_index.emplace(r.name, static_cast<int>(m.regions.size())).second) {
      throw Error(at(where + ": defined twice", kv.first));
    }
    m.regions.push_back(std::move(r));
  }
  if (const YAML::Node groups = root["groups"]) {
    for (const auto& kv : groups) {
      Group g;
      g.name = kv.first.as<std::string>();
      const std::string where = name + ": groups." + g.name;
      std::vector<std::string> members;
      try {
        members = kv.second.as<std::vector<std::string>>();
      } catch (const YAML::Exception&) {
        throw Error(at(where + ": expected a list of region names", kv.second));
      }
      if (members.size() < 2) throw Error(at(where + ": a group joins two or more regions", kv.second));
      for (const auto& r : members) {
        const auto it = source_index.find(r);
        if (it == source_index.end() || static_cast<size_t>(it->second) >= m.regions.size()) {
          throw Error(at(where + ": '" + r + "' is not a region", kv.second));
        }
        g.regions.push_back(it->second);
      }
      if (!source_index.emplace(g.name, static_cast<int>(m.regions.size() + m.groups.size())).second) {
        throw Error(at(where + ": the name is already a region or group", kv.first));
      }
      m.groups.push_back(std::move(g));
    }
  }
  const YAML::Node targets = root["targets"];
  if (!targets || !targets.IsMap()) throw Error(name + ": 'targets' must map every blendshape to a region or group");
  std::map<std::string, int> mapped;
  for (const auto& kv : targets) {
    const auto t = kv.first.as<std::string>();
    const auto src = kv.second.as<std::string>();
    if (std::find(names.begin(), names.end(), t) == names.end()) {
      // An ARKit shape this character lacks: the map also serves characters that have it.
      if (is_known_target_name(t)) continue;
      throw Error(at(name + ": targets." + t + ": not a blendshape of the data (another blendshape set?)", kv.first));
    }
    const auto it = source_index.find(src);
    if (it == source_index.end()) throw Error(at(name + ": targets." + t + ": '" + src + "' is no region or group", kv.second));
    mapped[t] = it->second;
  }
  for (const auto& t : names) {
    const auto it = mapped.find(t);
    if (it == mapped.end()) {
      throw Error(name + ": blendshape '" + t + "' of the data is not mapped in targets (another blendshape set? "
                         "give it a region or group in a copy of the file, the train config's `regions`)");
    }
    m.target_source.push_back(it->second);
    m.target_names.push_back(t);
  }
  return m;
}
}  // namespace

std::string RegionMap::source_name(int s) const {
  const auto r = static_cast<size_t>(s);
  return r < regions.size() ? regions[r].name : groups[r - regions.size()].name;
}

size_t RegionMap::max_region_points() const {
  size_t m = 0;
  for (const auto& r : regions) m = std::max(m, r.points.size());
  return m;
}

std::vector<std::vector<int>> RegionMap::point_lists() const {
  std::vector<std::vector<int>> out;
  for (const auto& r : regions) out.push_back(r.points);
  return out;
}

std::vector<std::string> RegionMap::region_names() const {
  std::vector<std::string> out;
  for (const auto& r : regions) out.push_back(r.name);
  return out;
}

size_t RegionMap::max_group_regions() const {
  size_t m = 0;
  for (const auto& g : groups) m = std::max(m, g.regions.size());
  return m;
}

RegionMap parse_region_map(const std::string& text, const std::string& name,
                           const std::vector<std::string>& names) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw Error(name + ": not valid YAML: " + e.what());
  }
  if (!root.IsMap()) throw Error(name + ": expected a mapping with regions, groups, targets");
  try {
    return region_map_of(root, name, names);
  } catch (const YAML::Exception& e) {  // a key or value of the wrong kind (a list as a name, ...)
    throw Error(name + ": malformed (" + e.msg + " at line " + std::to_string(e.mark.line + 1) + ")");
  }
}


RegionMap load_region_map(const std::filesystem::path& file, const std::vector<std::string>& names) {
  return parse_region_map(read_file(file), file.filename().string(), names);
}

}  // namespace fxr::train
