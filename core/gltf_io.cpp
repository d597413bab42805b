#include "core/gltf_io.hpp"

#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <string_view>

#include "core/appearance.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_read.hpp"
#include "core/hash.hpp"

namespace fxr {
namespace {

using tinygltf::Value;

// Appends raw bytes as one buffer view (4-byte aligned) and returns its index.
int add_view(tinygltf::Model& m, const void* data, size_t bytes, int target = 0) {
  auto& buf = m.buffers[0].data;
  while (buf.size() % 4) buf.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = buf.size();
  view.byteLength = bytes;
  view.target = target;
  const auto* p = static_cast<const unsigned char*>(data);
  buf.insert(buf.end(), p, p + bytes);
  m.bufferViews.push_back(view);
  return static_cast<int>(m.bufferViews.size()) - 1;
}

void min_max(const std::vector<Vec3>& v, tinygltf::Accessor& acc) {
  Vec3 lo = Vec3::Constant(0), hi = Vec3::Constant(0);
  if (!v.empty()) lo = hi = v[0];
  for (const auto& p : v) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  acc.minValues = {lo.x(), lo.y(), lo.z()};
  acc.maxValues = {hi.x(), hi.y(), hi.z()};
}

int add_vec3_accessor(tinygltf::Model& m, const std::vector<Vec3>& v, bool bounds) {
  tinygltf::Accessor acc;
  acc.bufferView = add_view(m, v.data(), v.size() * sizeof(Vec3), TINYGLTF_TARGET_ARRAY_BUFFER);
  acc.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  acc.count = v.size();
  acc.type = TINYGLTF_TYPE_VEC3;
  if (bounds) min_max(v, acc);
  m.accessors.push_back(acc);
  return static_cast<int>(m.accessors.size()) - 1;
}

Value vec3_value(const Vec3& v) {
  return Value(Value::Array{Value(double(v.x())), Value(double(v.y())), Value(double(v.z()))});
}

template <typename Range>
Value int_array(const Range& r) {
  Value::Array a;
  for (auto x : r) a.emplace_back(static_cast<int>(x));
  return Value(std::move(a));
}

using gltf::fail;
using gltf::read_indices;
using gltf::read_vec3;

const Value& member(const Value& obj, const char* key, const std::string& file) {
  if (!obj.IsObject() || !obj.Has(key)) fail(file, std::string("extras.fxr lacks '") + key + "'");
  return obj.Get(key);
}

double number(const Value& v, const std::string& file) {
  if (!v.IsNumber() || !std::isfinite(v.GetNumberAsDouble())) fail(file, "extras.fxr: expected a number");
  return v.GetNumberAsDouble();
}

// A count or an id: a whole number that fits (casting anything else is undefined).
uint32_t id_number(const Value& v, const std::string& file) {
  const double x = number(v, file);
  if (x < 0 || x > 2147483647.0 || x != std::floor(x)) fail(file, "extras.fxr: expected an id or count");
  return static_cast<uint32_t>(x);
}

float float_number(const Value& v, const std::string& file) {
  const double x = number(v, file);
  if (std::abs(x) > 1e30) fail(file, "extras.fxr: number out of range");
  return static_cast<float>(x);
}

template <size_t N>
std::array<uint32_t, N> id_array(const Value& v, const std::string& file, const char* what) {
  if (!v.IsArray() || v.ArrayLen() != N) fail(file, std::string("extras.fxr.") + what + ": wrong length");
  std::array<uint32_t, N> out{};
  for (size_t i = 0; i < N; ++i) out[i] = id_number(v.Get(static_cast<int>(i)), file);
  return out;
}

Vec3 vec3_of(const Value& v, const std::string& file) {
  if (!v.IsArray() || v.ArrayLen() != 3) fail(file, "extras.fxr: expected [x, y, z]");
  return Vec3(float_number(v.Get(0), file), float_number(v.Get(1), file), float_number(v.Get(2), file));
}

}  // namespace

// Float data of `count` elements of `type` as an accessor (with the min/max
// an animation input needs; `target` TINYGLTF_TARGET_ARRAY_BUFFER for a
// vertex attribute).
int add_float_accessor(tinygltf::Model& m, const float* data, size_t count, int type, size_t components,
                       bool bounds, int target = 0) {
  tinygltf::Accessor acc;
  acc.bufferView = add_view(m, data, count * components * sizeof(float), target);
  acc.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  acc.count = count;
  acc.type = type;
  if (bounds && count) {
    acc.minValues = {*std::min_element(data, data + count)};
    acc.maxValues = {*std::max_element(data, data + count)};
  }
  m.accessors.push_back(acc);
  return static_cast<int>(m.accessors.size()) - 1;
}

void add_animation(tinygltf::Model& m, const Character& c, const CharacterAnimation& a) {
  const size_t keys = a.times.size();
  if (keys == 0) throw Error("animation: no keys");
  if (a.weights.size() != keys * c.targets.size()) throw Error("animation: weights do not fit keys x targets");
  if (!a.rotations.empty() && a.rotations.size() != keys) throw Error("animation: rotations do not fit the keys");
  // The pivot node at the head centre rotates; the mesh node under it is
  // shifted back, so the head turns about its own centre as in the renderer.
  tinygltf::Node& mesh_node = m.nodes[0];
  const Vec3& h = c.head_centre;
  mesh_node.translation = {-h.x(), -h.y(), -h.z()};
  tinygltf::Node pivot;
  pivot.name = "head_pivot";
  pivot.translation = {h.x(), h.y(), h.z()};
  pivot.children = {0};
  m.nodes.push_back(pivot);
  m.scenes[0].nodes = {1};

  tinygltf::Animation anim;
  anim.name = "retarget";
  const int input = add_float_accessor(m, a.times.data(), keys, TINYGLTF_TYPE_SCALAR, 1, true);
  // One linear sampler over the shared key times and the channel it drives.
  auto channel = [&](int output, int node, const char* path) {
    tinygltf::AnimationSampler sampler;
    sampler.input = input;
    sampler.output = output;
    sampler.interpolation = "LINEAR";
    anim.samplers.push_back(sampler);
    tinygltf::AnimationChannel ch;
    ch.sampler = static_cast<int>(anim.samplers.size()) - 1;
    ch.target_node = node;
    ch.target_path = path;
    anim.channels.push_back(ch);
  };
  channel(add_float_accessor(m, a.weights.data(), a.weights.size(), TINYGLTF_TYPE_SCALAR, 1, false), 0, "weights");
  if (!a.rotations.empty()) {
    channel(add_float_accessor(m, a.rotations[0].data(), keys, TINYGLTF_TYPE_VEC4, 4, false), 1, "rotation");
  }
  m.animations.push_back(anim);
}

std::string character_to_glb(const Character& c, const CharacterAnimation* animation) {
  c.validate();
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "fxr";
  m.buffers.resize(1);

  const int pos = add_vec3_accessor(m, c.neutral, true);
  const int nrm = add_vec3_accessor(m, vertex_normals(c.neutral, c.triangles), false);
  const Appearance appearance = compute_appearance(c);
  const Palette palette = default_palette();
  std::vector<Vec3> colour = vertex_albedo(appearance, palette);
  // A textured part's colour is its texture's: COLOR_0 multiplies it, so white.
  for (const auto& part : c.parts) {
    if (part.base_color_texture < 0) continue;
    for (uint32_t v = part.first; v < part.first + part.count; ++v) colour[v] = Vec3::Ones();
  }
  // An animation is for viewers and engines (retarget's --glb, fxr view): its
  // lashes blend as the renderers draw them, strands whose cover is COLOR_0's
  // alpha (solid, three.js showed heavy eyeliner). The character file keeps
  // its opaque RGB: datasets and runs name it by the hash of its bytes.
  const std::vector<float> cover = animation ? lash_cover(c, appearance) : std::vector<float>{};
  int col = -1;
  if (cover.empty()) {
    col = add_vec3_accessor(m, colour, false);
  } else {
    std::vector<float> rgba;
    rgba.reserve(4 * colour.size());
    for (size_t v = 0; v < colour.size(); ++v) rgba.insert(rgba.end(), {colour[v].x(), colour[v].y(), colour[v].z(), cover[v]});
    col = add_float_accessor(m, rgba.data(), colour.size(), TINYGLTF_TYPE_VEC4, 4, false, TINYGLTF_TARGET_ARRAY_BUFFER);
  }
  int uv = -1;
  if (!c.uvs.empty()) {
    uv = add_float_accessor(m, c.uvs[0].data(), c.uvs.size(), TINYGLTF_TYPE_VEC2, 2, false, TINYGLTF_TARGET_ARRAY_BUFFER);
  }
  // The textures as the import found them: encoded bytes in the binary buffer.
  if (!c.textures.empty()) {
    tinygltf::Sampler sampler;
    sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
    sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
    m.samplers.push_back(sampler);
  }
  for (const Texture& t : c.textures) {
    tinygltf::Image image;
    image.mimeType = t.mime;
    image.bufferView = add_view(m, t.bytes.data(), t.bytes.size());
    m.images.push_back(image);
    tinygltf::Texture texture;
    texture.sampler = 0;
    texture.source = static_cast<int>(m.images.size()) - 1;
    m.textures.push_back(texture);
  }

  // Sparse morph targets: indices + deltas only (base is zeros).
  std::vector<int> target_accessors;
  for (const auto& t : c.targets) {
    tinygltf::Accessor acc;
    acc.bufferView = -1;
    acc.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    acc.count = c.vertex_count();
    acc.type = TINYGLTF_TYPE_VEC3;
    std::vector<Vec3> bounds = t.deltas;
    bounds.push_back(Vec3::Zero());  // untouched vertices have zero delta
    min_max(bounds, acc);
    acc.sparse.isSparse = true;
    acc.sparse.count = static_cast<int>(t.indices.size());
    acc.sparse.indices.bufferView = add_view(m, t.indices.data(), t.indices.size() * 4);
    acc.sparse.indices.byteOffset = 0;
    acc.sparse.indices.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    acc.sparse.values.bufferView = add_view(m, t.deltas.data(), t.deltas.size() * sizeof(Vec3));
    acc.sparse.values.byteOffset = 0;
    if (t.indices.empty()) {  // glTF forbids an empty sparse block: a dense zero target
      acc.sparse = {};
      acc.sparse.isSparse = false;
      std::vector<Vec3> zeros(c.vertex_count(), Vec3::Zero());
      acc.bufferView = add_view(m, zeros.data(), zeros.size() * sizeof(Vec3));
    }
    m.accessors.push_back(acc);
    target_accessors.push_back(static_cast<int>(m.accessors.size()) - 1);
  }

  tinygltf::Mesh mesh;
  mesh.name = "head";
  size_t tri = 0;
  for (const auto& part : c.parts) {
    std::vector<uint32_t> idx;
    while (tri < c.triangles.size() && part.contains(c.triangles[tri][0])) {
      idx.insert(idx.end(), c.triangles[tri].begin(), c.triangles[tri].end());
      ++tri;
    }
    if (idx.empty()) continue;
    tinygltf::Accessor ia;
    ia.bufferView = add_view(m, idx.data(), idx.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    ia.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    ia.count = idx.size();
    ia.type = TINYGLTF_TYPE_SCALAR;
    m.accessors.push_back(ia);

    const Material mat = appearance.material[part.first];
    tinygltf::Material gm;
    gm.name = part.name;
    // The colour lives in COLOR_0 (painted lips and brows); helpers are invisible.
    gm.pbrMetallicRoughness.baseColorFactor = {1.0, 1.0, 1.0, mat == Material::Hidden ? 0.0 : 1.0};
    gm.pbrMetallicRoughness.metallicFactor = 0.0;
    gm.pbrMetallicRoughness.roughnessFactor = 0.6;
    if (mat == Material::Hidden || (mat == Material::Lashes && !cover.empty())) gm.alphaMode = "BLEND";
    gm.doubleSided = part.name.starts_with("eyelashes");
    gm.pbrMetallicRoughness.baseColorTexture.index = part.base_color_texture;
    gm.normalTexture.index = part.normal_texture;
    m.materials.push_back(gm);

    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    prim.indices = static_cast<int>(m.accessors.size()) - 1;
    prim.material = static_cast<int>(m.materials.size()) - 1;
    prim.attributes = {{"POSITION", pos}, {"NORMAL", nrm}, {"COLOR_0", col}};
    if (uv >= 0) prim.attributes["TEXCOORD_0"] = uv;
    for (int a : target_accessors) prim.targets.push_back({{"POSITION", a}});
    mesh.primitives.push_back(prim);
  }
  if (tri != c.triangles.size()) throw Error("character triangles are not grouped by part");
  mesh.weights.assign(c.targets.size(), 0.0);

  Value::Array names;
  for (const auto& t : c.targets) names.emplace_back(t.name);
  Value::Object fxr;
  fxr["format_version"] = Value(kCharacterFormatVersion);
  fxr["landmarks"] = int_array(c.landmarks);
  fxr["jaw_right_substitutes"] = int_array(c.jaw_right_substitutes);
  fxr["jaw_left_substitutes"] = int_array(c.jaw_left_substitutes);
  Value::Array parts;
  for (const auto& p : c.parts) {
    Value::Object part{{"name", Value(p.name)},
                       {"first", Value(static_cast<int>(p.first))},
                       {"count", Value(static_cast<int>(p.count))}};
    // Only where there is one, so an untextured character keeps its bytes.
    if (p.base_color_texture >= 0) part["base_color_texture"] = Value(p.base_color_texture);
    if (p.normal_texture >= 0) part["normal_texture"] = Value(p.normal_texture);
    parts.emplace_back(std::move(part));
  }
  fxr["parts"] = Value(std::move(parts));
  Value::Array eyes;
  for (const auto& e : c.eyes) {
    eyes.emplace_back(Value::Object{{"centre", vec3_value(e.centre)}, {"radius", Value(double(e.radius))}});
  }
  fxr["eyes"] = Value(std::move(eyes));  // [left, right], subject's sides
  fxr["head_centre"] = vec3_value(c.head_centre);
  fxr["identity"] = Value(c.identity);
  Value::Array coeffs;
  for (double x : c.identity_coefficients) coeffs.emplace_back(x);
  fxr["identity_coefficients"] = Value(std::move(coeffs));
  // Identity modes: plain accessors no primitive uses (viewers ignore them).
  Value::Array modes;
  for (const auto& mode : c.identity_modes) modes.emplace_back(add_vec3_accessor(m, mode, false));
  if (!modes.empty()) fxr["identity_modes"] = Value(std::move(modes));
  mesh.extras = Value(Value::Object{{"targetNames", Value(std::move(names))}, {"fxr", Value(std::move(fxr))}});
  m.meshes.push_back(mesh);

  tinygltf::Node node;
  node.name = "head";
  node.mesh = 0;
  m.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes = {0};
  m.scenes.push_back(scene);
  m.defaultScene = 0;
  if (animation) add_animation(m, c, *animation);

  std::ostringstream out;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&m, out, false, true)) throw Error("glTF serialisation failed");
  return std::move(out).str();
}

void save_character(const Character& c, const std::filesystem::path& path) {
  write_file_atomic(path, character_to_glb(c));
}

Character load_character(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::vector<std::string> image_bytes;
  const tinygltf::Model m = gltf::read_gltf_model(path, &image_bytes);
  if (m.meshes.size() != 1) fail(file, "expected exactly one mesh, found " + std::to_string(m.meshes.size()));
  const auto& mesh = m.meshes[0];
  if (mesh.primitives.empty()) fail(file, "mesh has no primitives");
  const auto& p0 = mesh.primitives[0];
  if (p0.targets.empty()) fail(file, "mesh has no morph targets (blendshapes)");
  if (!mesh.extras.IsObject() || !mesh.extras.Has("fxr")) {
    fail(file, "not an fxr character (mesh.extras.fxr missing; import it with `fxr character import`)");
  }
  const auto pos_it = p0.attributes.find("POSITION");
  if (pos_it == p0.attributes.end()) fail(file, "primitive without POSITION");

  Character c;
  c.neutral = read_vec3(m, pos_it->second, file);
  if (const auto uv_it = p0.attributes.find("TEXCOORD_0"); uv_it != p0.attributes.end()) {
    const std::vector<float> uv = gltf::read_floats(m, uv_it->second, 2, file);
    if (uv.size() != 2 * c.neutral.size()) fail(file, "TEXCOORD_0 is not one pair per vertex");
    for (size_t v = 0; v < c.neutral.size(); ++v) c.uvs.emplace_back(uv[2 * v], uv[2 * v + 1]);
  }
  for (size_t i = 0; i < m.images.size(); ++i) {
    const std::string what = "texture image " + std::to_string(i);
    if (image_bytes[i].empty()) fail(file, what + " has no data");
    const std::string mime = gltf::image_mime(image_bytes[i]);
    if (mime.empty()) fail(file, what + " is neither PNG nor JPEG (corrupt?)");
    if (mime == "image/png") {
      const auto [w, h] = gltf::png_size(image_bytes[i]);
      if (w == 0 || h == 0 || w > 16384 || h > 16384) {
        fail(file, what + " is " + std::to_string(w) + " x " + std::to_string(h) + " pixels (fxr reads 1-16384 a side)");
      }
    }
    c.textures.push_back({mime, image_bytes[i]});
  }
  for (const auto& prim : mesh.primitives) {
    const auto it = prim.attributes.find("POSITION");
    if (it == prim.attributes.end() || it->second != pos_it->second) {
      fail(file, "primitives must share one POSITION accessor");
    }
    if (prim.mode != TINYGLTF_MODE_TRIANGLES) fail(file, "only triangle primitives are supported");
    if (prim.indices < 0) fail(file, "primitive without indices");
    if (static_cast<size_t>(prim.indices) >= m.accessors.size()) fail(file, "primitive refers to a missing accessor");
    const auto& ia = m.accessors[static_cast<size_t>(prim.indices)];
    const auto idx = read_indices(m, ia.bufferView, ia.byteOffset, ia.componentType, ia.count, file,
                                  c.neutral.size());
    if (idx.size() % 3) fail(file, "index count is not a multiple of 3");
    for (size_t i = 0; i < idx.size(); i += 3) c.triangles.push_back({idx[i], idx[i + 1], idx[i + 2]});
  }

  const Value& names = mesh.extras.Has("targetNames") ? mesh.extras.Get("targetNames") : Value();
  if (!names.IsArray() || names.ArrayLen() != p0.targets.size()) {
    fail(file, "mesh.extras.targetNames missing or not one name per morph target");
  }
  for (size_t k = 0; k < p0.targets.size(); ++k) {
    const auto it = p0.targets[k].find("POSITION");
    if (it == p0.targets[k].end()) fail(file, "morph target without POSITION");
    const std::vector<Vec3> d = read_vec3(m, it->second, file);
    if (d.size() != c.neutral.size()) fail(file, "morph target size differs from the mesh");
    SparseTarget t;
    t.name = names.Get(static_cast<int>(k)).Get<std::string>();
    for (uint32_t v = 0; v < d.size(); ++v) {
      if (d[v] != Vec3::Zero()) {
        t.indices.push_back(v);
        t.deltas.push_back(d[v]);
      }
    }
    c.targets.push_back(std::move(t));
  }

  const Value& fx = mesh.extras.Get("fxr");
  const int version = static_cast<int>(id_number(member(fx, "format_version", file), file));
  if (version != kCharacterFormatVersion) {
    fail(file, "character format version " + std::to_string(version) + ", this fxr reads " +
                   std::to_string(kCharacterFormatVersion));
  }
  c.landmarks = id_array<kNumLandmarks>(member(fx, "landmarks", file), file, "landmarks");
  c.jaw_right_substitutes = id_array<8>(member(fx, "jaw_right_substitutes", file), file, "jaw_right_substitutes");
  c.jaw_left_substitutes = id_array<8>(member(fx, "jaw_left_substitutes", file), file, "jaw_left_substitutes");
  const Value& parts = member(fx, "parts", file);
  for (size_t i = 0; i < parts.ArrayLen(); ++i) {
    const Value& p = parts.Get(static_cast<int>(i));
    VertexRange part{member(p, "name", file).Get<std::string>(), id_number(member(p, "first", file), file),
                     id_number(member(p, "count", file), file)};
    if (p.Has("base_color_texture")) part.base_color_texture = static_cast<int>(id_number(p.Get("base_color_texture"), file));
    if (p.Has("normal_texture")) part.normal_texture = static_cast<int>(id_number(p.Get("normal_texture"), file));
    c.parts.push_back(std::move(part));
  }
  const Value& eyes = member(fx, "eyes", file);
  if (!eyes.IsArray() || eyes.ArrayLen() != 2) fail(file, "extras.fxr.eyes: expected two eyeballs");
  for (int s = 0; s < 2; ++s) {
    c.eyes[static_cast<size_t>(s)].centre = vec3_of(member(eyes.Get(s), "centre", file), file);
    c.eyes[static_cast<size_t>(s)].radius = float_number(member(eyes.Get(s), "radius", file), file);
  }
  c.head_centre = vec3_of(member(fx, "head_centre", file), file);
  c.identity = member(fx, "identity", file).Get<std::string>();
  // tinygltf drops empty arrays, so the generic face has no coefficient list.
  const Value& coeffs = fx.Has("identity_coefficients") ? fx.Get("identity_coefficients") : Value();
  for (size_t i = 0; i < coeffs.ArrayLen(); ++i) c.identity_coefficients.push_back(number(coeffs.Get(static_cast<int>(i)), file));
  if (fx.Has("identity_modes")) {
    const Value& modes = fx.Get("identity_modes");
    for (size_t i = 0; i < modes.ArrayLen(); ++i) {
      c.identity_modes.push_back(read_vec3(m, static_cast<int>(id_number(modes.Get(static_cast<int>(i)), file)), file));
    }
  }
  try {
    c.validate();
  } catch (const Error& e) {
    fail(file, e.what());
  }
  return c;
}

namespace {
constexpr std::string_view kRecordHash = "#fnv1a=";
}  // namespace

std::string character_record(const std::filesystem::path& file) {
  return file.filename().string() + std::string(kRecordHash) + hex(fnv1a(read_file(file)));
}

std::string record_hash(const std::string& record) {
  const auto at = record.find(kRecordHash);
  return at == std::string::npos ? "" : record.substr(at + kRecordHash.size());
}

std::optional<std::filesystem::path> locate_character(const std::string& record,
                                                      const std::vector<std::filesystem::path>& folders) {
  const auto at = record.find(kRecordHash);
  if (at == std::string::npos || at == 0) return std::nullopt;
  const std::string name = record.substr(0, at);
  for (const auto& folder : folders) {
    const std::filesystem::path p = folder / name;
    std::error_code ec;
    if (std::filesystem::is_regular_file(p, ec) && character_record(p) == record) return p;
  }
  return std::nullopt;
}

}  // namespace fxr
