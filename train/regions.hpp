#pragma once
// The landmark regions, region groups and target-to-source map that give the
// `conv` and `full` networks their structure (configs/regions.yaml).
#include <filesystem>
#include <string>
#include <vector>

namespace fxr::train {

struct Region {
  std::string name;
  std::vector<int> points;  // iBUG 68 indices, in contour order
};

struct Group {
  std::string name;
  std::vector<int> regions;  // indices into RegionMap::regions
};

struct RegionMap {
  std::vector<Region> regions;
  std::vector<Group> groups;
  // Per target, in the blendshape order: a source s, a region when
  // s < regions.size(), else group s - regions.size().
  std::vector<int> target_source;
  std::vector<std::string> target_names;

  size_t sources() const { return regions.size() + groups.size(); }
  std::string source_name(int s) const;
  size_t max_region_points() const;
  // Each region's points, and its names, in file order (per-region figures).
  std::vector<std::vector<int>> point_lists() const;
  std::vector<std::string> region_names() const;
  size_t max_group_regions() const;
};

// Parses the YAML text (`name` in messages) for these blendshapes, in their
// order. Throws fxr::Error naming the key when a target of `names` is not
// mapped, a mapped name is not in `names`, a point or region is unknown.
RegionMap parse_region_map(const std::string& text, const std::string& name,
                           const std::vector<std::string>& names);
RegionMap load_region_map(const std::filesystem::path& file, const std::vector<std::string>& names);

}  // namespace fxr::train
