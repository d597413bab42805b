#include "core/yaml_util.hpp"

#include "core/atomic_file.hpp"

namespace fxr {

YamlMap::YamlMap(YAML::Node node, std::string where) : node_(node), where_(std::move(where)) {
  if (node_ && !node_.IsMap() && !node_.IsNull()) throw Error(where_ + ": expected a mapping");
}

YamlMap YamlMap::load(const std::filesystem::path& file) {
  require_file(file, "config file");
  try {
    return YamlMap(YAML::LoadFile(file.string()), file.filename().string());
  } catch (const YAML::Exception& e) {
    throw Error(file.string() + ": not valid YAML (" + e.msg + " at line " +
                std::to_string(e.mark.line + 1) + ")");
  }
}

YamlMap YamlMap::parse(const std::string& text, const std::string& name) {
  try {
    return YamlMap(YAML::Load(text), name);
  } catch (const YAML::Exception& e) {
    throw Error(name + ": not valid YAML (" + e.msg + " at line " + std::to_string(e.mark.line + 1) + ")");
  }
}

bool YamlMap::has(const std::string& key) const { return node_ && node_[key]; }

void YamlMap::get_path(const std::string& key, std::filesystem::path& out, const std::filesystem::path& base_dir) {
  std::string s;
  get(key, s);
  if (!s.empty()) out = base_dir / s;
}

YamlMap YamlMap::map(const std::string& key) {
  if (!has(key)) return YamlMap(YAML::Node(), where_ + "." + key);
  used_.insert(key);
  return YamlMap(node_[key], where_ + "." + key);
}

std::vector<YamlMap> YamlMap::list(const std::string& key) {
  std::vector<YamlMap> out;
  if (!has(key)) return out;
  used_.insert(key);
  const YAML::Node seq = node_[key];
  if (!seq.IsSequence()) throw Error(where_ + "." + key + ": expected a list");
  for (size_t i = 0; i < seq.size(); ++i) {
    out.emplace_back(seq[i], where_ + "." + key + "[" + std::to_string(i) + "]");
  }
  return out;
}

void YamlMap::finish() const {
  if (!node_ || !node_.IsMap()) return;
  for (const auto& kv : node_) {
    if (!kv.first.IsScalar()) {
      throw Error(where_ + ": a key that is not a name (line " + std::to_string(kv.first.Mark().line + 1) + ")");
    }
    const auto key = kv.first.as<std::string>();
    if (!used_.contains(key)) {
      throw Error(where_ + ": unknown key '" + key + "' (line " + std::to_string(kv.first.Mark().line + 1) + ")");
    }
  }
}

YamlSections::YamlSections(YamlMap root) { sections_.emplace("", std::move(root)); }

YamlMap& YamlSections::section(const std::string& path) {
  if (const auto it = sections_.find(path); it != sections_.end()) return it->second;
  auto [parent, name] = leaf(path);
  return sections_.emplace(path, parent.map(name)).first->second;
}

std::pair<YamlMap&, std::string> YamlSections::leaf(const std::string& key) {
  const auto dot = key.rfind('.');
  if (dot == std::string::npos) return {root(), key};
  return {section(key.substr(0, dot)), key.substr(dot + 1)};
}

void YamlSections::finish() const {
  for (const auto& [path, m] : sections_) m.finish();
}

}  // namespace fxr
