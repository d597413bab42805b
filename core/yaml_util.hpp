#pragma once
// Strict YAML reading: every key a config file sets must be one we read, so a
// typo ("fov_y_dge") is an error naming the file and key, never silently ignored.
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <map>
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
  // A path relative to base_dir (unchanged when absent or empty).
  void get_path(const std::string& key, std::filesystem::path& out, const std::filesystem::path& base_dir);
  // An enum by name: parse(text) returns the value or throws fxr::Error,
  // which is reported under this key.
  template <typename T, typename Parse>
  void get_enum(const std::string& key, T& out, Parse&& parse) {
    std::string s;
    get(key, s);
    if (s.empty()) return;
    try {
      out = parse(s);
    } catch (const Error& e) {
      throw Error(where_ + "." + key + ": " + e.what());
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

// A document whose settings are named by dotted paths ("pose.yaw.sigma"),
// the way a config's one list of settings names them: each section opens
// once, and finish() rejects unknown keys at every level.
class YamlSections {
 public:
  explicit YamlSections(YamlMap root);
  YamlMap& root() { return sections_.at(""); }
  // The mapping holding key's last part (its sections opened), and that part.
  std::pair<YamlMap&, std::string> leaf(const std::string& key);
  void finish() const;

 private:
  YamlMap& section(const std::string& path);
  std::map<std::string, YamlMap> sections_;  // by path; "" is the root
};

}  // namespace fxr
