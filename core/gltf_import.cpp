#include "core/gltf_import.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <set>

#include "core/error.hpp"
#include "core/gltf_read.hpp"

namespace fxr {
namespace {

using gltf::fail;
using tinygltf::Value;
using Mat4 = Eigen::Matrix4d;

std::string lower(std::string s) {
  for (auto& ch : s) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return s;
}

// Lower-case letters and digits only: "Mouth_Smile-L" -> "mouthsmilel".
std::string key_of(const std::string& s) {
  std::string k;
  for (const char ch : s) {
    if (std::isalnum(static_cast<unsigned char>(ch))) k += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  }
  return k;
}

Mat4 local_matrix(const tinygltf::Node& n) {
  Mat4 m = Mat4::Identity();
  if (n.matrix.size() == 16) {
    for (int i = 0; i < 16; ++i) m(i % 4, i / 4) = n.matrix[static_cast<size_t>(i)];  // column-major
    return m;
  }
  Eigen::Affine3d a = Eigen::Affine3d::Identity();
  if (n.translation.size() == 3) a.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4) a.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]).normalized());
  if (n.scale.size() == 3) a.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return a.matrix();
}

// World matrix of every node reachable from the scene's roots (identity for the rest).
std::vector<Mat4> world_matrices(const tinygltf::Model& m, std::vector<int>& order, const std::string& file) {
  std::vector<Mat4> world(m.nodes.size(), Mat4::Identity());
  std::vector<int> roots;
  if (!m.scenes.empty()) {
    roots = m.scenes[static_cast<size_t>(m.defaultScene >= 0 ? m.defaultScene : 0)].nodes;
  } else {
    std::vector<bool> child(m.nodes.size(), false);
    for (const auto& n : m.nodes) for (int c : n.children) if (c >= 0 && size_t(c) < child.size()) child[size_t(c)] = true;
    for (size_t i = 0; i < m.nodes.size(); ++i) if (!child[i]) roots.push_back(static_cast<int>(i));
  }
  std::vector<bool> seen(m.nodes.size(), false);
  std::vector<std::pair<int, Mat4>> stack;
  for (auto it = roots.rbegin(); it != roots.rend(); ++it) stack.emplace_back(*it, Mat4::Identity());
  while (!stack.empty()) {
    auto [i, parent] = stack.back();
    stack.pop_back();
    if (i < 0 || static_cast<size_t>(i) >= m.nodes.size()) fail(file, "a scene refers to a missing node");
    if (seen[size_t(i)]) fail(file, "node " + std::to_string(i) + " has two parents (or a cycle)");
    seen[size_t(i)] = true;
    world[size_t(i)] = parent * local_matrix(m.nodes[size_t(i)]);
    order.push_back(i);
    const auto& ch = m.nodes[size_t(i)].children;
    for (auto it = ch.rbegin(); it != ch.rend(); ++it) stack.emplace_back(*it, world[size_t(i)]);
  }
  return world;
}

enum class Kind { Skin, Eye, Iris, Lashes, Brows, Teeth, Tongue, Mouth, EyeSocket, Hidden };

// fxr's own part names (a character fxr wrote, imported again) keep their meaning.
bool own_part_name(const std::string& n) {
  static const std::set<std::string> names = {
      "face", "head_neck", "mouth_socket", "eye_socket_left", "eye_socket_right", "gums_tongue", "teeth",
      "sclera_left", "iris_left", "sclera_right", "iris_right", "lacrimal_fluid_left", "lacrimal_fluid_right",
      "eye_blend_left", "eye_blend_right", "eye_occlusion_left", "eye_occlusion_right", "eyelashes_left",
      "eyelashes_right"};
  return names.contains(n);
}

Kind classify(const std::string& names, bool transparent) {
  const std::string s = lower(names);
  auto has = [&](const char* w) { return s.find(w) != std::string::npos; };
  if (has("occlusion") || has("tear") || has("lacrimal") || has("cornea") || has("shadow")) return Kind::Hidden;
  if (has("lash")) return Kind::Lashes;
  if (has("brow")) return Kind::Brows;
  if (has("teeth") || has("tooth")) return Kind::Teeth;
  if (has("tongue") || has("gum")) return Kind::Tongue;
  // An eye socket is drawn as a cavity too, but keeps its name: the renderer
  // leaves the eye sockets out of the ambient occlusion (shaded, the lid rims
  // became dark corners the iris module took for the iris).
  if (has("socket") && has("eye")) return Kind::EyeSocket;
  if (has("mouth") || has("cavity") || has("socket")) return Kind::Mouth;
  if (has("iris") || has("pupil")) return Kind::Iris;
  if (has("eye") && !has("lid")) return Kind::Eye;  // an eyelid mesh is skin
  // An unnamed see-through part is a shading helper; a named eye may be
  // see-through where its cornea is.
  return transparent ? Kind::Hidden : Kind::Skin;
}

bool sided(Kind k) { return k == Kind::Eye || k == Kind::Iris || k == Kind::Lashes || k == Kind::EyeSocket; }

// One primitive's triangles over its own vertices, in the file's frame.
struct Piece {
  std::string own_name;  // an fxr part name, or ""
  std::string label;     // node/mesh/material, for the report
  Kind kind = Kind::Skin;
  std::vector<Vec3> positions;
  std::vector<Triangle> triangles;                  // local ids
  std::vector<std::vector<Vec3>> deltas;            // per global target: per local vertex (empty: none)
  std::vector<Eigen::Vector2f> uvs;                 // TEXCOORD_0 per local vertex (empty: none)
  int base_color_image = -1, normal_image = -1;     // the file's images its material draws with
};

// The file's image a material's texture slot draws from, or -1 (with a note
// when it is there but fxr cannot use it).
int texture_image(const tinygltf::Model& m, const tinygltf::TextureInfo& slot, int tex_coord, const std::string& what,
                  std::set<std::string>& notes) {
  const int t = slot.index;
  if (t < 0) return -1;
  if (tex_coord != 0) {
    notes.insert(what + ": draws with TEXCOORD_" + std::to_string(tex_coord) + ", fxr reads TEXCOORD_0 only: left out");
    return -1;
  }
  if (slot.extensions.contains("KHR_texture_transform")) {
    notes.insert(what + ": KHR_texture_transform is not applied: left out");
    return -1;
  }
  if (size_t(t) >= m.textures.size()) return -1;
  const int src = m.textures[size_t(t)].source;
  if (src < 0 || size_t(src) >= m.images.size()) {
    notes.insert(what + ": its image is in an extension's format (WebP, KTX2): left out");
    return -1;
  }
  return src;
}


// VRM presets with an ARKit meaning, by (mesh, morph target).
std::map<std::pair<int, int>, std::string> vrm_names(const tinygltf::Model& m) {
  std::map<std::pair<int, int>, std::string> out;
  const std::map<std::string, std::string> preset = {{"blink_l", "eyeBlinkLeft"}, {"blink_r", "eyeBlinkRight"},
                                                     {"blinkleft", "eyeBlinkLeft"}, {"blinkright", "eyeBlinkRight"},
                                                     {"a", "jawOpen"}, {"aa", "jawOpen"}};
  auto one_bind = [&](const Value& binds, const std::string& name, bool by_node) {
    if (!binds.IsArray() || binds.ArrayLen() != 1) return;
    const Value& b = binds.Get(0);
    const char* where = by_node ? "node" : "mesh";
    if (!b.Has(where) || !b.Has("index")) return;
    int mesh = b.Get(where).GetNumberAsInt();
    if (by_node) mesh = mesh >= 0 && size_t(mesh) < m.nodes.size() ? m.nodes[size_t(mesh)].mesh : -1;
    out[{mesh, b.Get("index").GetNumberAsInt()}] = name;
  };
  if (const auto it = m.extensions.find("VRM"); it != m.extensions.end() && it->second.Has("blendShapeMaster")) {
    const Value& groups = it->second.Get("blendShapeMaster").Get("blendShapeGroups");
    for (size_t i = 0; groups.IsArray() && i < groups.ArrayLen(); ++i) {
      const Value& g = groups.Get(static_cast<int>(i));
      if (!g.Has("presetName")) continue;
      const auto p = preset.find(lower(g.Get("presetName").Get<std::string>()));
      if (p != preset.end() && g.Has("binds")) one_bind(g.Get("binds"), p->second, false);
    }
  }
  if (const auto it = m.extensions.find("VRMC_vrm"); it != m.extensions.end() && it->second.Has("expressions")) {
    const Value& pr = it->second.Get("expressions").Get("preset");
    for (const auto& key : pr.Keys()) {
      const auto p = preset.find(lower(key));
      if (p != preset.end() && pr.Get(key).Has("morphTargetBinds")) one_bind(pr.Get(key).Get("morphTargetBinds"), p->second, true);
    }
  }
  return out;
}

std::vector<std::string> target_names_of(const tinygltf::Mesh& mesh, const tinygltf::Primitive& prim) {
  std::vector<std::string> names;
  for (const Value* v : {&mesh.extras, &prim.extras}) {
    if (v->IsObject() && v->Has("targetNames") && v->Get("targetNames").IsArray()) {
      const Value& a = v->Get("targetNames");
      for (size_t i = 0; i < a.ArrayLen(); ++i) {
        names.push_back(a.Get(static_cast<int>(i)).IsString() ? a.Get(static_cast<int>(i)).Get<std::string>() : "");
      }
      if (names.size() == prim.targets.size()) return names;
      names.clear();
    }
  }
  for (size_t k = 0; k < prim.targets.size(); ++k) names.push_back("target_" + std::to_string(k));
  return names;
}

}  // namespace

std::string normalized_target_name(const std::string& name) {
  static const std::map<std::string, std::string> by_key = [] {
    std::map<std::string, std::string> m;
    for (const auto& n : known_target_names()) m[key_of(n)] = n;
    return m;
  }();
  std::string n = name;
  if (const size_t dot = n.find_last_of(".:|"); dot != std::string::npos && dot + 2 < n.size()) {
    // "blendShape1.jawOpen", "Face:jawOpen"; but ".L" / ".R" are sides (Blender).
    const std::string tail = n.substr(dot + 1);
    if (key_of(tail) != "l" && key_of(tail) != "r") n = tail;
  }
  std::string k = key_of(n);
  // A side suffix after a separator (ICT "_L", Blender ".R"): Left / Right.
  if (n.size() > 2 && (n[n.size() - 2] == '_' || n[n.size() - 2] == '.' || n[n.size() - 2] == '-')) {
    const char s = static_cast<char>(std::tolower(static_cast<unsigned char>(n.back())));
    if (s == 'l' || s == 'r') k = k.substr(0, k.size() - 1) + (s == 'l' ? "left" : "right");
  }
  for (const std::string prefix : {"", "arkit", "bs", "blendshape", "shape"}) {
    if (!k.starts_with(prefix)) continue;
    const auto it = by_key.find(k.substr(prefix.size()));
    if (it != by_key.end()) return it->second;
  }
  return "";
}

std::map<std::string, std::string> load_name_map(const std::filesystem::path& file) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(file.string());
  } catch (const YAML::BadFile&) {
    throw Error(file.string() + ": cannot read the name map");
  } catch (const YAML::Exception& e) {
    throw Error(file.string() + ": not YAML (" + e.msg + ")");
  }
  if (!root.IsMap()) throw Error(file.string() + ": expected a map from the file's target names to fxr names");
  std::map<std::string, std::string> out;
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    if (kv.second.IsNull()) {
      out[key] = "";
    } else if (kv.second.IsScalar()) {
      out[key] = kv.second.as<std::string>();
    } else {
      throw Error(file.string() + ": '" + key + "': expected a name or null");
    }
  }
  return out;
}

Character import_gltf(const std::filesystem::path& path, const GltfImportOptions& options, GltfImportReport& report) {
  const std::string file = path.string();
  std::vector<std::string> image_bytes;
  const tinygltf::Model m = gltf::read_gltf_model(path, &image_bytes);
  std::set<std::string> texture_notes;
  for (const auto& ext : m.extensionsRequired) {
    if (ext == "KHR_draco_mesh_compression" || ext == "EXT_meshopt_compression" || ext == "KHR_mesh_quantization") {
      fail(file, "uses " + ext + ", which fxr does not decode; decompress it first (e.g. `gltf-transform copy " +
                     path.filename().string() + " plain.glb`, or `gltf-transform dequantize`)");
    }
  }
  std::vector<int> order;
  const std::vector<Mat4> world = world_matrices(m, order, file);
  const auto vrm = vrm_names(m);

  // Targets by fxr name, in first-seen order.
  std::vector<std::string> target_names;
  std::map<std::string, std::string> source_of;  // fxr name -> the file's
  std::set<std::string> ignored;
  std::set<std::string> file_names;  // every morph target name the file has
  auto target_slot = [&](const std::string& file_name, const std::string& vrm_name) -> int {
    file_names.insert(file_name);
    std::string name;
    if (const auto it = options.names.find(file_name); it != options.names.end()) {
      name = it->second;
    } else {
      name = normalized_target_name(file_name);
      if (name.empty()) name = vrm_name;
    }
    if (name.empty()) {
      ignored.insert(file_name);
      return -1;
    }
    if (const auto it = source_of.find(name); it != source_of.end()) {
      if (it->second != file_name) {
        fail(file, "morph targets '" + it->second + "' and '" + file_name + "' both stand for " + name +
                       "; map one of them to another name (or to null) with --names");
      }
    } else {
      source_of[name] = file_name;
      target_names.push_back(name);
      report.driven.emplace_back(file_name, name);
    }
    return static_cast<int>(std::find(target_names.begin(), target_names.end(), name) - target_names.begin());
  };

  // Primitives of one mesh often share their positions and morph targets
  // (fxr's own files: 19 parts over one vertex array): each accessor is read once.
  std::map<int, std::vector<Vec3>> read_once;
  auto vec3 = [&](int accessor) -> const std::vector<Vec3>& {
    auto it = read_once.find(accessor);
    if (it == read_once.end()) it = read_once.emplace(accessor, gltf::read_vec3(m, accessor, file)).first;
    return it->second;
  };
  std::vector<Piece> pieces;
  std::set<std::string> wanted(options.meshes.begin(), options.meshes.end()), matched;
  bool any_skin = false;
  for (const int ni : order) {
    const tinygltf::Node& node = m.nodes[size_t(ni)];
    if (node.mesh < 0) continue;
    if (static_cast<size_t>(node.mesh) >= m.meshes.size()) fail(file, "node '" + node.name + "' refers to a missing mesh");
    const tinygltf::Mesh& mesh = m.meshes[size_t(node.mesh)];
    if (!wanted.empty()) {
      if (wanted.contains(node.name)) matched.insert(node.name);
      else if (wanted.contains(mesh.name)) matched.insert(mesh.name);
      else continue;
    }
    // A skin's joints at the pose the file stores; the mesh node's own
    // transform does not apply to a skinned mesh (glTF 2.0, 3.7.3).
    std::vector<Mat4> joint;
    if (node.skin >= 0) {
      if (static_cast<size_t>(node.skin) >= m.skins.size()) fail(file, "node '" + node.name + "' refers to a missing skin");
      const auto& skin = m.skins[size_t(node.skin)];
      std::vector<float> ibm;
      if (skin.inverseBindMatrices >= 0) ibm = gltf::read_floats(m, skin.inverseBindMatrices, 16, file);
      for (size_t j = 0; j < skin.joints.size(); ++j) {
        const int jn = skin.joints[j];
        if (jn < 0 || size_t(jn) >= m.nodes.size()) fail(file, "a skin refers to a missing joint");
        Mat4 inv = Mat4::Identity();
        if (ibm.size() >= 16 * (j + 1)) {
          for (int i = 0; i < 16; ++i) inv(i % 4, i / 4) = ibm[16 * j + size_t(i)];
        }
        joint.push_back(world[size_t(jn)] * inv);
      }
      any_skin = true;
    }
    for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
      const tinygltf::Primitive& prim = mesh.primitives[pi];
      if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) continue;  // points, lines: nothing to render
      if (prim.extensions.contains("KHR_draco_mesh_compression")) {
        fail(file, "mesh '" + mesh.name + "' is Draco-compressed; decompress it first (e.g. `gltf-transform copy`)");
      }
      const auto pos_it = prim.attributes.find("POSITION");
      if (pos_it == prim.attributes.end()) continue;
      const std::vector<Vec3>& pos = vec3(pos_it->second);
      std::vector<uint32_t> idx;
      if (prim.indices >= 0) {
        if (static_cast<size_t>(prim.indices) >= m.accessors.size()) fail(file, "primitive refers to a missing accessor");
        const auto& ia = m.accessors[size_t(prim.indices)];
        idx = gltf::read_indices(m, ia.bufferView, ia.byteOffset, ia.componentType, ia.count, file, pos.size());
      } else {
        for (uint32_t i = 0; i < pos.size(); ++i) idx.push_back(i);
      }
      if (idx.size() % 3) fail(file, "mesh '" + mesh.name + "': index count is not a multiple of 3");
      // The primitive's own vertices, in ascending file order.
      std::vector<uint32_t> used(idx.begin(), idx.end());
      std::sort(used.begin(), used.end());
      used.erase(std::unique(used.begin(), used.end()), used.end());
      if (used.empty()) continue;
      std::vector<int64_t> local(pos.size(), -1);
      for (size_t i = 0; i < used.size(); ++i) local[used[i]] = static_cast<int64_t>(i);

      // Per vertex: the matrix that takes it to the world.
      std::vector<Mat4> to_world;
      if (!joint.empty()) {
        const auto j_it = prim.attributes.find("JOINTS_0"), w_it = prim.attributes.find("WEIGHTS_0");
        if (j_it == prim.attributes.end() || w_it == prim.attributes.end()) {
          fail(file, "mesh '" + mesh.name + "' is skinned but lacks JOINTS_0 / WEIGHTS_0");
        }
        const std::vector<float> js = gltf::read_floats(m, j_it->second, 4, file);
        const std::vector<float> ws = gltf::read_floats(m, w_it->second, 4, file);
        if (js.size() != 4 * pos.size() || ws.size() != 4 * pos.size()) fail(file, "mesh '" + mesh.name + "': skin data of the wrong length");
        for (const uint32_t v : used) {
          Mat4 s = Mat4::Zero();
          double total = 0;
          for (int k = 0; k < 4; ++k) {
            const double w = ws[4 * v + size_t(k)];
            const auto j = static_cast<size_t>(js[4 * v + size_t(k)]);
            if (w == 0) continue;
            if (j >= joint.size()) fail(file, "mesh '" + mesh.name + "': a joint index beyond its skin");
            s += w * joint[j];
            total += w;
          }
          to_world.push_back(total > 0 ? Mat4(s / total) : world[size_t(ni)]);
        }
      }
      const Mat4& node_world = world[size_t(ni)];
      Piece piece;
      const std::string material = prim.material >= 0 && size_t(prim.material) < m.materials.size()
                                       ? m.materials[size_t(prim.material)].name
                                       : "";
      piece.label = node.name + "/" + mesh.name + "/" + material;
      for (const std::string& n : {material, mesh.name, node.name}) {
        if (own_part_name(n)) {
          piece.own_name = n;
          break;
        }
      }
      bool transparent = false;
      if (prim.material >= 0 && size_t(prim.material) < m.materials.size()) {
        const auto& mat = m.materials[size_t(prim.material)];
        transparent = mat.alphaMode == "BLEND" && mat.pbrMetallicRoughness.baseColorFactor.size() == 4 &&
                      mat.pbrMetallicRoughness.baseColorFactor[3] < 0.1;
        const auto& base = mat.pbrMetallicRoughness.baseColorTexture;
        piece.base_color_image = texture_image(m, base, base.texCoord, "material '" + material + "' base colour", texture_notes);
        const tinygltf::TextureInfo normal_slot = [&] {
          tinygltf::TextureInfo t;
          t.index = mat.normalTexture.index;
          t.extensions = mat.normalTexture.extensions;
          return t;
        }();
        piece.normal_image =
            texture_image(m, normal_slot, mat.normalTexture.texCoord, "material '" + material + "' normal map", texture_notes);
        if (piece.base_color_image >= 0 || piece.normal_image >= 0) {
          const auto uv_it = prim.attributes.find("TEXCOORD_0");
          if (uv_it == prim.attributes.end()) {
            texture_notes.insert("material '" + material + "': textured but its mesh has no TEXCOORD_0: left out");
            piece.base_color_image = piece.normal_image = -1;
          } else {
            const std::vector<float> uv = gltf::read_floats(m, uv_it->second, 2, file);
            if (uv.size() != 2 * pos.size()) fail(file, "mesh '" + mesh.name + "': TEXCOORD_0 of the wrong length");
            for (const uint32_t v : used) piece.uvs.emplace_back(uv[2 * v], uv[2 * v + 1]);
          }
        }
      }
      piece.kind = classify(material + " " + mesh.name + " " + node.name, transparent);
      for (size_t i = 0; i < used.size(); ++i) {
        const Mat4& t = to_world.empty() ? node_world : to_world[i];
        piece.positions.push_back((t * pos[used[i]].cast<double>().homogeneous()).head<3>().cast<float>());
      }
      for (size_t i = 0; i < idx.size(); i += 3) {
        piece.triangles.push_back({static_cast<uint32_t>(local[idx[i]]), static_cast<uint32_t>(local[idx[i + 1]]),
                                   static_cast<uint32_t>(local[idx[i + 2]])});
      }
      const std::vector<std::string> names = target_names_of(mesh, prim);
      for (size_t k = 0; k < prim.targets.size(); ++k) {
        const auto vrm_it = vrm.find({node.mesh, static_cast<int>(k)});
        const int slot = target_slot(names[k], vrm_it == vrm.end() ? "" : vrm_it->second);
        if (slot < 0) continue;
        const auto t_it = prim.targets[k].find("POSITION");
        if (t_it == prim.targets[k].end()) continue;
        const std::vector<Vec3>& d = vec3(t_it->second);
        if (d.size() != pos.size()) fail(file, "mesh '" + mesh.name + "': a morph target's size differs from its mesh");
        if (piece.deltas.size() <= size_t(slot)) piece.deltas.resize(size_t(slot) + 1);
        auto& out = piece.deltas[size_t(slot)];
        out.assign(used.size(), Vec3::Zero());
        for (size_t i = 0; i < used.size(); ++i) {
          const Mat4& t = to_world.empty() ? node_world : to_world[i];
          out[i] = (t.topLeftCorner<3, 3>() * d[used[i]].cast<double>()).cast<float>();
        }
      }
      pieces.push_back(std::move(piece));
    }
  }
  for (const auto& w : wanted) {
    if (!matched.contains(w)) fail(file, "--mesh " + w + ": no node or mesh of that name");
  }
  for (const auto& [from, to] : options.names) {
    if (!file_names.contains(from)) fail(file, "--names: '" + from + "' is no morph target of this file (a typo?)");
  }
  if (pieces.empty()) fail(file, "no triangle mesh" + std::string(wanted.empty() ? "" : " among the --mesh ones"));
  if (target_names.empty()) {
    if (ignored.empty()) fail(file, "no morph targets (blendshapes): fxr drives a head's morph targets");
    fail(file, "none of its " + std::to_string(ignored.size()) + " morph targets has a name fxr knows (e.g. '" +
                   *ignored.begin() + "'); map them to ARKit names with --names MAP.yaml");
  }
  for (auto& p : pieces) p.deltas.resize(target_names.size());
  if (any_skin) report.notes.push_back("skinned meshes posed at the pose the file stores");

  // The face: where the expressions move the skin. Its centre, the skin
  // around it and the direction between them tell the scale and facing.
  Eigen::Vector3d moved = Eigen::Vector3d::Zero();
  double moved_w = 0;
  Eigen::Vector3f lo = Vec3::Constant(1e30f), hi = Vec3::Constant(-1e30f);
  for (const auto& p : pieces) {
    for (const auto& d : p.deltas) {
      for (size_t i = 0; i < d.size(); ++i) {
        const double w = d[i].norm();
        if (w == 0) continue;
        moved += w * p.positions[i].cast<double>();
        moved_w += w;
        lo = lo.cwiseMin(p.positions[i]);
        hi = hi.cwiseMax(p.positions[i]);
      }
    }
  }
  if (moved_w == 0) fail(file, "its morph targets move nothing");
  moved /= moved_w;
  const float extent = (hi - lo).maxCoeff();
  // A face's expressions span a few tenths of a metre; a file in centimetres
  // or millimetres is brought to metres, anything else is refused.
  double scale = 1;
  for (const double s : {1.0, 0.01, 0.001}) {
    if (double(extent) * s >= 0.05 && double(extent) * s <= 0.6) {
      scale = s;
      break;
    }
    if (s == 0.001) {
      fail(file, "its expressions span " + std::to_string(extent) +
                     " units, not a human head's size in metres, centimetres or millimetres");
    }
  }
  if (scale != 1) report.notes.push_back(std::string("units: ") + (scale == 0.01 ? "centimetres" : "millimetres") + " -> metres");
  Eigen::Vector3d skin = Eigen::Vector3d::Zero();
  double skin_n = 0;
  for (const auto& p : pieces) {
    if (p.kind != Kind::Skin) continue;
    for (const auto& v : p.positions) {
      if ((v.array() >= lo.array()).all() && (v.array() <= hi.array()).all()) {
        skin += v.cast<double>();
        skin_n += 1;
      }
    }
  }
  const Eigen::Vector3d facing = skin_n > 0 ? Eigen::Vector3d(moved - skin / skin_n) : Eigen::Vector3d(0, 0, 1);
  // The quarter turn about +Y that brings the face nearest +Z.
  const int quarter = std::abs(facing.z()) >= std::abs(facing.x()) ? (facing.z() >= 0 ? 0 : 2) : (facing.x() >= 0 ? 3 : 1);
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(quarter * M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  if (quarter) report.notes.push_back("facing: turned " + std::to_string(quarter * 90) + " degrees about +Y to face +Z");
  const Eigen::Vector3d centre = turn * (0.5 * (lo + hi).cast<double>());
  auto place = [&](const Vec3& v) { return Vec3((scale * (turn * v.cast<double>() - centre)).cast<float>()); };
  auto place_delta = [&](const Vec3& d) { return Vec3((scale * (turn * d.cast<double>())).cast<float>()); };

  // Parts: eyes and lashes split at the face's midline (x = 0 now).
  struct Out {
    std::string name;
    const Piece* piece;
    std::vector<uint32_t> triangles;  // piece triangle ids
  };
  std::vector<Out> outs;
  size_t face_piece = 0, most = 0;
  for (size_t i = 0; i < pieces.size(); ++i) {
    if (pieces[i].kind != Kind::Skin || !pieces[i].own_name.empty()) continue;
    size_t n = 0;
    for (const auto& d : pieces[i].deltas) for (const auto& v : d) n += v != Vec3::Zero();
    if (n >= most) {
      if (n > most || most == 0) face_piece = i;
      most = std::max(most, n);
    }
  }
  std::map<std::string, int> used_names;
  auto unique = [&](const std::string& base) {
    const int k = used_names[base]++;
    return k == 0 ? base : base + "_" + std::to_string(k + 1);
  };
  for (size_t i = 0; i < pieces.size(); ++i) {
    const Piece& p = pieces[i];
    std::vector<uint32_t> all(p.triangles.size());
    for (uint32_t t = 0; t < all.size(); ++t) all[t] = t;
    if (!p.own_name.empty()) {
      outs.push_back({unique(p.own_name), &p, all});
      continue;
    }
    if (sided(p.kind)) {
      std::vector<uint32_t> side[2];  // subject's left (+X), right
      for (uint32_t t = 0; t < p.triangles.size(); ++t) {
        float x = 0;
        for (uint32_t v : p.triangles[t]) x += place(p.positions[v]).x();
        side[x >= 0 ? 0 : 1].push_back(t);
      }
      const char* base = p.kind == Kind::Eye         ? "sclera"
                         : p.kind == Kind::Iris      ? "iris"
                         : p.kind == Kind::EyeSocket ? "eye_socket"
                                                     : "eyelashes";
      for (int s = 0; s < 2; ++s) {
        if (!side[s].empty()) outs.push_back({unique(std::string(base) + (s == 0 ? "_left" : "_right")), &p, side[s]});
      }
      continue;
    }
    std::string base;
    switch (p.kind) {
      case Kind::Skin: base = i == face_piece ? "face" : "skin"; break;
      case Kind::Brows: base = "brows"; break;
      case Kind::Teeth: base = "teeth"; break;
      case Kind::Tongue: base = "gums_tongue"; break;
      case Kind::Mouth: base = "mouth_socket"; break;
      default: base = "helper"; break;
    }
    outs.push_back({unique(base), &p, all});
  }

  Character c;
  c.targets.resize(target_names.size());
  for (size_t k = 0; k < target_names.size(); ++k) c.targets[k].name = target_names[k];
  // The file's images the kept parts draw with, each carried once as it is.
  std::map<int, int> texture_of;  // file image -> character texture (-1: unusable)
  auto carry = [&](int image) -> int {
    if (image < 0) return -1;
    if (const auto it = texture_of.find(image); it != texture_of.end()) return it->second;
    const std::string& bytes = image_bytes[size_t(image)];
    const std::string mime = gltf::image_mime(bytes);
    int id = -1;
    if (bytes.empty()) {
      texture_notes.insert("image " + std::to_string(image) + " ('" + m.images[size_t(image)].uri + "'): not found: left out");
    } else if (mime.empty()) {
      texture_notes.insert("image " + std::to_string(image) + " is neither PNG nor JPEG: left out");
    } else {
      id = static_cast<int>(c.textures.size());
      c.textures.push_back({mime, bytes});
    }
    texture_of[image] = id;
    return id;
  };
  bool textured = false;
  for (const auto& o : outs) textured |= !o.piece->uvs.empty();
  for (const auto& o : outs) {
    const Piece& p = *o.piece;
    // The part's vertices in the file's order (a part that is a whole
    // primitive keeps its vertex ids, offset).
    std::vector<int64_t> id(p.positions.size(), -1);
    for (const uint32_t t : o.triangles) for (const uint32_t v : p.triangles[t]) id[v] = 0;
    const auto first = static_cast<uint32_t>(c.neutral.size());
    for (uint32_t v = 0; v < id.size(); ++v) {
      if (id[v] < 0) continue;
      id[v] = static_cast<int64_t>(c.neutral.size());
      c.neutral.push_back(place(p.positions[v]));
      if (textured) c.uvs.push_back(p.uvs.empty() ? Eigen::Vector2f::Zero() : p.uvs[v]);
      for (size_t k = 0; k < p.deltas.size(); ++k) {
        if (p.deltas[k].empty() || p.deltas[k][v] == Vec3::Zero()) continue;
        c.targets[k].indices.push_back(static_cast<uint32_t>(id[v]));
        c.targets[k].deltas.push_back(place_delta(p.deltas[k][v]));
      }
    }
    for (const uint32_t t : o.triangles) {
      const Triangle& f = p.triangles[t];
      c.triangles.push_back({static_cast<uint32_t>(id[f[0]]), static_cast<uint32_t>(id[f[1]]), static_cast<uint32_t>(id[f[2]])});
    }
    const auto count = static_cast<uint32_t>(c.neutral.size()) - first;
    VertexRange part{o.name, first, count};
    part.base_color_texture = carry(p.base_color_image);
    part.normal_texture = carry(p.normal_image);
    std::string looks;
    if (part.base_color_texture >= 0) looks += ", base colour texture " + std::to_string(part.base_color_texture);
    if (part.normal_texture >= 0) looks += ", normal map " + std::to_string(part.normal_texture);
    c.parts.push_back(part);
    report.parts.push_back(o.name + " <- " + p.label + ": " + std::to_string(count) + " vertices" + looks);
  }
  for (const auto& n : ignored) report.ignored.push_back(n);
  for (const auto& n : texture_notes) report.notes.push_back("textures: " + n);
  if (std::none_of(c.parts.begin(), c.parts.end(), [](const VertexRange& r) {
        return r.base_color_texture >= 0 || r.normal_texture >= 0;
      })) {
    c.uvs.clear();  // nothing draws with them
  }
  auto has = [&](const std::string& n) {
    return std::find(target_names.begin(), target_names.end(), n) != target_names.end();
  };
  for (const auto& n : known_target_names()) {
    // ARKit's single browInnerUp / cheekPuff and ICT's two sides stand in for each other.
    const bool other_form = single_of_side(n + "Left") == n ? has(n + "Left") : has(single_of_side(n));
    if (!has(n) && !other_form) report.missing.push_back(n);
  }
  c.identity = "gltf:" + path.filename().string();
  c.eyes = fit_eyes(c, c.neutral);
  c.head_centre = head_centre_of(c.eyes);
  c.validate();
  return c;
}

}  // namespace fxr
