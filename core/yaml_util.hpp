#pragma once
// Strict YAML reading: every key a config file sets must be one we read, so a
// typo ("fov_y_dge") is an error naming the file and key, never silently ignored.
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace fxr {

class YamlMap {
 public:
  // `where` is the file name plus the key path, used in every message.
  YamlMap(YAML::Node node, std::string where);
  static YamlMap load(const std::filesystem::path& file);
  // From text already read (`name` is used in messages).
  static YamlMap parse(const std::string& text, const std::string& name);

  bool has(const std::string& key) const;
  // Overwrites `out` if the key is present (defaults stay otherwise).
  template <typename T>
  void get(const std::string& key, T& out) {
    if (!node_[key]) return;
    used_.insert(key);
    try {
      out = node_[key].as<T>();
    } catch (const YAML::Exception&) {
      throw Error(where_ + "." + key + " (line " + std::to_string(node_[key].Mark().line + 1) +
                  "): wrong type or value");
    }
  }
  YamlMap map(const std::string& key);
  // A sequence of mappings (e.g. a list of lights); empty when absent.
  std::vector<YamlMap> list(const std::string& key);
  // Throws on keys that were never read.
  void finish() const;
  const std::string& where() const { return where_; }

 private:
  YAML::Node node_;
  std::string where_;
  std::set<std::string> used_;
};

}  // namespace fxr
