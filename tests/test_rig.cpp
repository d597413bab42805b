// Anyone's head: the glTF import (names, parts, units, facing, skins, bad
// files) and the landmarks dlib finds on renders, checked against ICT's own.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cmath>
#include <cstdio>
#include <sstream>

#include "core/atomic_file.hpp"
#include "core/gltf_import.hpp"
#include "face/detector.hpp"
#include "rig/identity.hpp"
#include "rig/landmarks.hpp"
#include "rig/skin.hpp"
#include "render/face_renderer.hpp"
#include "test_util.hpp"

namespace fxr {
namespace {

namespace fs = std::filesystem;
using tinygltf::Value;

TEST(TargetNames, ArkitIctBlenderAndPrefixesNormalise) {
  EXPECT_EQ(normalized_target_name("jawOpen"), "jawOpen");
  EXPECT_EQ(normalized_target_name("JawOpen"), "jawOpen");
  EXPECT_EQ(normalized_target_name("blendShape1.jawOpen"), "jawOpen");
  EXPECT_EQ(normalized_target_name("mouthSmile_L"), "mouthSmileLeft");
  EXPECT_EQ(normalized_target_name("Mouth_Smile_R"), "mouthSmileRight");
  EXPECT_EQ(normalized_target_name("eyeBlink.L"), "eyeBlinkLeft");
  EXPECT_EQ(normalized_target_name("ARKit_browInnerUp"), "browInnerUp");
  EXPECT_EQ(normalized_target_name("cheek_puff"), "cheekPuff");
  EXPECT_EQ(normalized_target_name("Fcl_MTH_A"), "");
  EXPECT_EQ(normalized_target_name("smile"), "");
  EXPECT_EQ(normalized_target_name(""), "");
}

// ICT's character as another tool would write it: in centimetres, facing -Z
// (VRM 0.x), placed off the origin, materials and targets named its way, no
// fxr extras.
fs::path foreign_ict(const std::string& name, const std::function<void(tinygltf::Model&)>& edit = {}) {
  tinygltf::Model m;
  tinygltf::TinyGLTF io;
  std::string err, warn;
  const std::string bytes = read_file(test::kCharacterFile);
  EXPECT_TRUE(io.LoadBinaryFromMemory(&m, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()),
                                      static_cast<unsigned>(bytes.size())));
  m.nodes[0].scale = {100, 100, 100};
  m.nodes[0].rotation = {0, 1, 0, 0};  // 180 degrees about +Y
  m.nodes[0].translation = {3, 150, -7};
  const std::map<std::string, std::string> materials = {
      {"face", "Skin_Head"}, {"head_neck", "Skin_Neck"}, {"mouth_socket", "MouthCavity"},
      {"eye_socket_left", "EyeSocket"}, {"eye_socket_right", "EyeSocket"}, {"gums_tongue", "Tongue"},
      {"teeth", "Teeth"}, {"sclera_left", "Eyeball"}, {"sclera_right", "Eyeball"}, {"iris_left", "Iris"},
      {"iris_right", "Iris"}, {"lacrimal_fluid_left", "TearLine"}, {"lacrimal_fluid_right", "TearLine"},
      {"eye_blend_left", "TearBlend"}, {"eye_blend_right", "TearBlend"}, {"eye_occlusion_left", "EyeOcclusion"},
      {"eye_occlusion_right", "EyeOcclusion"}, {"eyelashes_left", "Lashes"}, {"eyelashes_right", "Lashes"}};
  for (auto& mat : m.materials) mat.name = materials.at(mat.name);
  Value::Array names;
  const Value& old = m.meshes[0].extras.Get("targetNames");
  const std::map<std::string, std::string> renamed = {{"mouthSmileLeft", "Mouth_Smile_L"},
                                                      {"jawOpen", "blendShape1.jawOpen"},
                                                      {"eyeBlinkLeft", "EyeBlinkLeft"},
                                                      {"browDownLeft", "Fcl_BRW_Angry"}};
  for (size_t k = 0; k < old.ArrayLen(); ++k) {
    const std::string n = old.Get(static_cast<int>(k)).Get<std::string>();
    names.emplace_back(renamed.contains(n) ? renamed.at(n) : n);
  }
  m.meshes[0].extras = Value(Value::Object{{"targetNames", Value(std::move(names))}});
  if (edit) edit(m);
  std::ostringstream out;
  EXPECT_TRUE(io.WriteGltfSceneToStream(&m, out, false, true));
  const fs::path p = test::tmp_dir() / name;
  write_file_atomic(p, out.str());
  return p;
}

TEST(GltfImport, AnotherToolsHeadComesBackInFxrsFrame) {
  GltfImportReport own_report, report;
  const Character own = import_gltf(test::kCharacterFile, {}, own_report);
  const Character c = import_gltf(foreign_ict("foreign.glb"), {}, report);
  const Character& ict = test::ict();
  // Own part names kept; vertices a part's triangles share with the next are copied into it.
  ASSERT_EQ(own.parts.size(), ict.parts.size());
  for (size_t i = 0; i < ict.parts.size(); ++i) EXPECT_EQ(own.parts[i].name, ict.parts[i].name);
  const Vec3 shift = own.neutral[0] - ict.neutral[0];
  for (uint32_t v : {0u, 5000u, 9408u}) EXPECT_LT((own.neutral[v] - shift - ict.neutral[v]).norm(), 1e-6f);
  // Centimetres and -Z undone: the same mesh up to a translation (1e-5 m: float rounding of x100).
  ASSERT_EQ(c.vertex_count(), own.vertex_count());
  const Vec3 d0 = c.neutral[0] - own.neutral[0];
  float worst = 0;
  for (size_t v = 0; v < c.vertex_count(); ++v) worst = std::max(worst, (c.neutral[v] - own.neutral[v] - d0).norm());
  EXPECT_LT(worst, 2e-5f);
  bool turned = false, cm = false;
  for (const auto& n : report.notes) {
    turned |= n.find("180 degrees") != std::string::npos;
    cm |= n.find("centimetres") != std::string::npos;
  }
  EXPECT_TRUE(turned && cm);
  // Parts by their names: the eyes split by side, helpers hidden.
  std::vector<std::string> parts;
  for (const auto& p : c.parts) parts.push_back(p.name);
  EXPECT_EQ(parts, (std::vector<std::string>{"face", "skin", "mouth_socket", "eye_socket_left", "eye_socket_right",
                                             "gums_tongue", "teeth", "sclera_left", "iris_left", "sclera_right",
                                             "iris_right", "helper", "helper_2", "helper_3", "helper_4", "helper_5",
                                             "helper_6", "eyelashes_left", "eyelashes_right"}));
  EXPECT_LT((c.eyes[0].centre - own.eyes[0].centre - d0).norm(), 1e-5f);
  EXPECT_GT(c.eyes[0].centre.x(), 0.02f);  // the subject's left eye on +X
  // Names: 52 targets driven, the unknown one left out and reported.
  EXPECT_EQ(c.targets.size(), 52u);
  EXPECT_TRUE(c.find_target("mouthSmileLeft") && c.find_target("jawOpen") && c.find_target("eyeBlinkLeft"));
  EXPECT_FALSE(c.find_target("browDownLeft"));
  EXPECT_EQ(report.ignored, (std::vector<std::string>{"Fcl_BRW_Angry"}));
  EXPECT_EQ(report.missing, (std::vector<std::string>{"browDownLeft", "tongueOut"}));
  const SparseTarget& smile = c.targets[*c.find_target("mouthSmileLeft")];
  const SparseTarget& smile_own = own.targets[*own.find_target("mouthSmileLeft")];
  ASSERT_EQ(smile.indices, smile_own.indices);
  for (size_t i = 0; i < smile.deltas.size(); ++i) ASSERT_LT((smile.deltas[i] - smile_own.deltas[i]).norm(), 1e-6f);
  // A user's map renames and leaves out.
  GltfImportOptions o;
  o.names = {{"Fcl_BRW_Angry", "browDownLeft"}, {"mouthClose", ""}};
  GltfImportReport mapped;
  const Character cm2 = import_gltf(foreign_ict("foreign.glb"), o, mapped);
  EXPECT_TRUE(cm2.find_target("browDownLeft"));
  EXPECT_FALSE(cm2.find_target("mouthClose"));
}

// Appends a float accessor of `count` elements (`type`, `n` floats each).
int add_floats(tinygltf::Model& m, const std::vector<float>& v, int type, size_t count) {
  auto& buf = m.buffers[0].data;
  while (buf.size() % 4) buf.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = buf.size();
  view.byteLength = v.size() * 4;
  const auto* p = reinterpret_cast<const unsigned char*>(v.data());
  buf.insert(buf.end(), p, p + v.size() * 4);
  m.bufferViews.push_back(view);
  tinygltf::Accessor a;
  a.bufferView = static_cast<int>(m.bufferViews.size()) - 1;
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.count = count;
  a.type = type;
  m.accessors.push_back(a);
  return static_cast<int>(m.accessors.size()) - 1;
}

TEST(GltfImport, TexturesComeAlongAsTheFileHasThem) {
  const std::string png = test::halves_png(16, 16, {200, 40, 40}, {40, 40, 200});
  const fs::path file = foreign_ict("textured.glb", [&](tinygltf::Model& m) {
    // Planar coordinates of the file's own positions (before its node's transform).
    const int pos = m.meshes[0].primitives[0].attributes.at("POSITION");
    std::vector<float> xyz;
    {
      const auto& a = m.accessors[size_t(pos)];
      const auto& v = m.bufferViews[size_t(a.bufferView)];
      const auto* f = reinterpret_cast<const float*>(m.buffers[0].data.data() + v.byteOffset + a.byteOffset);
      xyz.assign(f, f + 3 * a.count);
    }
    const size_t n = xyz.size() / 3;
    std::vector<float> uv(2 * n);
    for (size_t v = 0; v < n; ++v) {
      uv[2 * v] = 0.5f + 2.5f * xyz[3 * v];
      uv[2 * v + 1] = 0.5f - 2.5f * xyz[3 * v + 1];
    }
    const int a = add_floats(m, uv, TINYGLTF_TYPE_VEC2, n);
    for (auto& p : m.meshes[0].primitives) p.attributes["TEXCOORD_0"] = a;
    auto& buf = m.buffers[0].data;
    while (buf.size() % 4) buf.push_back(0);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = buf.size();
    view.byteLength = png.size();
    buf.insert(buf.end(), png.begin(), png.end());
    m.bufferViews.push_back(view);
    tinygltf::Image image;
    image.mimeType = "image/png";
    image.bufferView = static_cast<int>(m.bufferViews.size()) - 1;
    m.images.push_back(image);
    tinygltf::Texture tex, webp;
    tex.source = 0;
    webp.source = -1;  // the WebP image named only through its extension
    webp.extensions["EXT_texture_webp"] = Value(Value::Object{{"source", Value(0)}});
    m.extensionsUsed.push_back("EXT_texture_webp");
    m.textures = {tex, webp};
    for (auto& mat : m.materials) {
      if (mat.name == "Skin_Head") mat.pbrMetallicRoughness.baseColorTexture.index = 0;
      if (mat.name == "Teeth") mat.pbrMetallicRoughness.baseColorTexture.index = 1;
    }
  });
  GltfImportReport report;
  const Character c = import_gltf(file, {}, report);
  ASSERT_EQ(c.textures.size(), 1u);
  EXPECT_EQ(c.textures[0].mime, "image/png");
  EXPECT_EQ(c.textures[0].bytes, png);
  ASSERT_EQ(c.uvs.size(), c.vertex_count());
  const VertexRange* face = c.find_part("face");
  ASSERT_TRUE(face);
  EXPECT_EQ(face->base_color_texture, 0);
  EXPECT_EQ(face->normal_texture, -1);
  EXPECT_EQ(c.find_part("teeth")->base_color_texture, -1);
  // Each vertex keeps its own coordinates: u - 2.5 x and v + 2.5 y are one
  // constant over the face (the import only moved and turned the head back).
  const uint32_t v0 = face->first;
  float worst = 0;
  for (uint32_t v = face->first; v < face->first + face->count; ++v) {
    worst = std::max(worst, std::abs((c.uvs[v].x() - 2.5f * c.neutral[v].x()) - (c.uvs[v0].x() - 2.5f * c.neutral[v0].x())));
    worst = std::max(worst, std::abs((c.uvs[v].y() + 2.5f * c.neutral[v].y()) - (c.uvs[v0].y() + 2.5f * c.neutral[v0].y())));
  }
  EXPECT_LT(worst, 1e-4f);
  bool listed = false, noted = false;
  for (const auto& p : report.parts) listed |= p.starts_with("face <- ") && p.ends_with("base colour texture 0");
  for (const auto& n : report.notes) noted |= n == "textures: material 'Teeth' base colour: its image is in an extension's format (WebP, KTX2): left out";
  EXPECT_TRUE(listed);
  EXPECT_TRUE(noted);
  // An untextured file brings no coordinates.
  GltfImportReport plain_report;
  EXPECT_TRUE(import_gltf(foreign_ict("plain.glb"), {}, plain_report).uvs.empty());
}

TEST(PaintedSkin, TexturesTheSkinKeepsItsPaintAndRepeatsBySeed) {
  const Character& c = test::ict();
  rig::SkinOptions o;
  o.width = 1024;
  o.height = 512;
  const Character s = rig::with_painted_skin(c, o);
  ASSERT_EQ(s.textures.size(), 2u);
  ASSERT_EQ(s.uvs.size(), c.vertex_count());
  for (const char* part : {"face", "head_neck"}) {
    EXPECT_EQ(s.find_part(part)->base_color_texture, 0) << part;
    EXPECT_EQ(s.find_part(part)->normal_texture, 1) << part;
  }
  EXPECT_EQ(s.find_part("teeth")->base_color_texture, -1);
  EXPECT_EQ(character_to_glb(rig::with_painted_skin(c, o)), character_to_glb(s)) << "same seed, same bytes";
  rig::SkinOptions other = o;
  other.seed = 2;
  EXPECT_NE(rig::with_painted_skin(c, other).textures[0].bytes, s.textures[0].bytes);

  // Drawn, the painted face keeps the painted colours on average (skin,
  // redder lips) and has a texture where the plain one is smooth.
  render::RenderConfig cfg;
  cfg.width = cfg.height = 512;
  render::FaceRenderer plain(c, cfg), painted(s, cfg);
  const render::Frame p = plain.render({}, {}), f = painted.render({}, {});
  auto patch = [](const render::Frame& fr, const Eigen::Vector2f& at, int half) {
    std::array<double, 3> mean{};
    double sum = 0, sum2 = 0;
    int m = 0;
    for (int y = int(at.y()) - half; y <= int(at.y()) + half; ++y) {
      for (int x = int(at.x()) - half; x <= int(at.x()) + half; ++x) {
        const uint8_t* px = fr.image.at(x, y);
        for (int ch = 0; ch < 3; ++ch) mean[size_t(ch)] += px[ch];
        const double lum = 0.3 * px[0] + 0.59 * px[1] + 0.11 * px[2];
        sum += lum;
        sum2 += lum * lum;
        ++m;
      }
    }
    for (auto& x : mean) x /= m;
    return std::pair{mean, std::sqrt(std::max(0.0, sum2 / m - (sum / m) * (sum / m)))};
  };
  const auto& lm = p.landmarks.points;
  const Eigen::Vector2f cheek = 0.5f * (lm[13] + lm[35]), lip = 0.5f * (lm[57] + lm[66]),
                        forehead = lm[27] + 0.9f * (lm[27] - lm[30]);
  for (const auto& [at, what] : {std::pair{cheek, "cheek"}, std::pair{forehead, "forehead"}}) {
    const auto [pm, ps] = patch(p, at, 3);
    const auto [fm, fs] = patch(f, at, 3);
    for (size_t ch = 0; ch < 3; ++ch) EXPECT_NEAR(fm[ch], pm[ch], 14) << what << " channel " << ch;
  }
  for (const render::Frame* fr : {&p, &f}) {
    const auto [lip_mean, lip_std] = patch(*fr, lip, 1);
    const auto [cheek_mean, cheek_std] = patch(*fr, cheek, 1);
    EXPECT_GT(lip_mean[0] - lip_mean[1], cheek_mean[0] - cheek_mean[1] + 10) << "lips redder than the cheek";
  }
  EXPECT_GT(patch(f, forehead, 12).second, 1.5 * patch(p, forehead, 12).second) << "the painted forehead has a texture";
  // A character with textures keeps them.
  EXPECT_NE(test::error_of([&] { rig::with_painted_skin(s, o); }).find("has textures of its own"), std::string::npos);
}

TEST(GltfImport, SkinsPoseAtTheStoredPoseAndVrmPresetsName) {
  // A skinned head: the mesh node's own transform must not apply (glTF
  // 3.7.3); each vertex follows its joints: half on a joint 10 cm up, half on
  // one 10 cm forward, at inverse bind matrices of identity.
  const fs::path skinned = foreign_ict("skinned.glb", [](tinygltf::Model& m) {
    m.nodes[0].scale.clear();
    m.nodes[0].rotation.clear();
    m.nodes[0].translation = {5, 5, 5};  // ignored: the mesh is skinned
    tinygltf::Node up, forward;
    up.name = "up";
    up.translation = {0, 0.1, 0};
    forward.name = "forward";
    forward.translation = {0, 0, 0.1};
    m.nodes.push_back(up);
    m.nodes.push_back(forward);
    m.scenes[0].nodes = {0, 1, 2};
    tinygltf::Skin skin;
    skin.joints = {1, 2};
    m.skins.push_back(skin);
    m.nodes[0].skin = 0;
    const size_t n = m.accessors[size_t(m.meshes[0].primitives[0].attributes.at("POSITION"))].count;
    std::vector<float> joints(4 * n, 0.0f), weights(4 * n, 0.0f);
    for (size_t v = 0; v < n; ++v) {
      joints[4 * v + 1] = 1;
      weights[4 * v] = weights[4 * v + 1] = 0.5f;
    }
    const int j = add_floats(m, joints, TINYGLTF_TYPE_VEC4, n), w = add_floats(m, weights, TINYGLTF_TYPE_VEC4, n);
    for (auto& p : m.meshes[0].primitives) {
      p.attributes["JOINTS_0"] = j;
      p.attributes["WEIGHTS_0"] = w;
    }
    // VRM 0.x: the preset blink_l names a morph target no name helps with.
    Value::Array names;
    const Value& old = m.meshes[0].extras.Get("targetNames");
    for (size_t k = 0; k < old.ArrayLen(); ++k) {
      const std::string t = old.Get(static_cast<int>(k)).Get<std::string>();
      names.emplace_back(t == "EyeBlinkLeft" ? "Fcl_EYE_Close_L" : t);
    }
    m.meshes[0].extras = Value(Value::Object{{"targetNames", Value(std::move(names))}});
    Value::Object bind{{"mesh", Value(0)}, {"index", Value(10)}, {"weight", Value(100)}};
    Value::Object group{{"presetName", Value(std::string("blink_l"))}, {"binds", Value(Value::Array{Value(bind)})}};
    Value::Object master{{"blendShapeGroups", Value(Value::Array{Value(group)})}};
    m.extensions["VRM"] = Value(Value::Object{{"blendShapeMaster", Value(master)}});
    m.extensionsUsed.push_back("VRM");
  });
  GltfImportReport own_report, report;
  const Character own = import_gltf(test::kCharacterFile, {}, own_report);
  const Character c = import_gltf(skinned, {}, report);
  ASSERT_EQ(c.vertex_count(), own.vertex_count());
  // Every vertex moved by (0, 0.05, 0.05), which the import's centring takes out again.
  const Vec3 d0 = c.neutral[0] - own.neutral[0];
  float worst = 0;
  for (size_t v = 0; v < c.vertex_count(); ++v) worst = std::max(worst, (c.neutral[v] - own.neutral[v] - d0).norm());
  EXPECT_LT(worst, 1e-5f);
  EXPECT_NE(std::find(report.notes.begin(), report.notes.end(), "skinned meshes posed at the pose the file stores"),
            report.notes.end());
  ASSERT_TRUE(c.find_target("eyeBlinkLeft"));
  const SparseTarget& blink = c.targets[*c.find_target("eyeBlinkLeft")];
  EXPECT_EQ(blink.indices, own.targets[*own.find_target("eyeBlinkLeft")].indices);
  bool named = false;
  for (const auto& [from, to] : report.driven) named |= from == "Fcl_EYE_Close_L" && to == "eyeBlinkLeft";
  EXPECT_TRUE(named);
}

TEST(DriveMap, PassesWeightsByNameAcrossBlendshapeSets) {
  Character arkit;  // ARKit's single inner brow and puff
  for (const char* n : {"jawOpen", "browInnerUp", "cheekPuff", "tongueOut"}) arkit.targets.push_back({n, {}, {}});
  const std::vector<std::string> ict = {"browInnerUpLeft", "browInnerUpRight", "jawOpen", "cheekPuffLeft",
                                        "cheekPuffRight", "mouthPressLeft"};
  const DriveMap m = drive_map(arkit, ict);
  EXPECT_EQ(m.dropped, (std::vector<std::string>{"mouthPressLeft"}));
  const float w[] = {0.2f, 0.6f, 0.5f, 0.0f, 1.0f, 0.9f};
  const Weights got = drive(m, w);
  ASSERT_EQ(got.size(), 3u);  // tongueOut: nothing drives it
  EXPECT_EQ(got[0].first, 0u);
  EXPECT_FLOAT_EQ(got[0].second, 0.5f);
  EXPECT_EQ(got[1].first, 1u);
  EXPECT_FLOAT_EQ(got[1].second, 0.4f);  // the mean of the two sides
  EXPECT_FLOAT_EQ(got[2].second, 0.5f);
  // And back: each side of ICT's takes ARKit's one.
  Character split;
  for (const char* n : {"browInnerUpLeft", "browInnerUpRight"}) split.targets.push_back({n, {}, {}});
  const float one[] = {0.0f, 0.7f};
  const Weights back = drive(drive_map(split, {"jawOpen", "browInnerUp"}), one);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_FLOAT_EQ(back[0].second, 0.7f);
  EXPECT_FLOAT_EQ(back[1].second, 0.7f);
}

TEST(GltfImport, WhatItCannotReadIsOneLine) {
  GltfImportReport r;
  const fs::path draco = foreign_ict("draco.glb", [](tinygltf::Model& m) {
    m.extensionsRequired.push_back("KHR_draco_mesh_compression");
    m.extensionsUsed.push_back("KHR_draco_mesh_compression");
  });
  EXPECT_NE(test::error_of([&] { import_gltf(draco, {}, r); }).find("KHR_draco_mesh_compression, which fxr does not decode; decompress it first (e.g. `gltf-transform"), std::string::npos);
  const fs::path bare = foreign_ict("no_targets.glb", [](tinygltf::Model& m) {
    for (auto& p : m.meshes[0].primitives) p.targets.clear();
    m.meshes[0].extras = Value();
  });
  EXPECT_EQ(test::error_of([&] { import_gltf(bare, {}, r); }),
            bare.string() + ": no morph targets (blendshapes): fxr drives a head's morph targets");
  const fs::path unnamed = foreign_ict("unnamed.glb", [](tinygltf::Model& m) { m.meshes[0].extras = Value(); });
  EXPECT_NE(test::error_of([&] { import_gltf(unnamed, {}, r); }).find("none of its 53 morph targets has a name fxr knows (e.g. 'target_0'); map them to ARKit names with --names MAP.yaml"), std::string::npos);
  GltfImportOptions twice;
  twice.names = {{"mouthClose", "jawOpen"}};
  EXPECT_NE(test::error_of([&] { import_gltf(foreign_ict("twice.glb"), twice, r); }).find("both stand for jawOpen"), std::string::npos);
  GltfImportOptions mesh;
  mesh.meshes = {"Body"};
  EXPECT_NE(test::error_of([&] { import_gltf(foreign_ict("mesh.glb"), mesh, r); }).find("--mesh Body: no node or mesh of that name"), std::string::npos);
  const fs::path tiny = foreign_ict("tiny.glb", [](tinygltf::Model& m) { m.nodes[0].scale = {1e-5, 1e-5, 1e-5}; });
  EXPECT_NE(test::error_of([&] { import_gltf(tiny, {}, r); }).find("not a human head's size"), std::string::npos);
}

// The automatic placement on ICT's own head against the vertices ICT's
// authors chose: dlib's conventions are not ICT's (the jaw contour most), so
// this is how far the two conventions lie apart, per region, in mm.
TEST(LandmarkPlacement, FindsIctsPointsWithinTheDetectorsConventions) {
  GltfImportReport report;
  Character c = import_gltf(test::kCharacterFile, {}, report);
  const face::LandmarkPredictor predictor;
  const rig::Placement placed = rig::place_landmarks(c, predictor, 0);
  const Character& ict = test::ict();
  const Vec3 shift = c.neutral[0] - ict.neutral[0];
  EXPECT_EQ(placed.faces, placed.views);
  const std::pair<const char*, std::pair<int, int>> regions[] = {
      {"jaw", {0, 17}}, {"brows", {17, 27}}, {"nose", {27, 36}}, {"eyes", {36, 48}}, {"lips", {48, 68}}};
  std::vector<float> all;
  for (const auto& [name, range] : regions) {
    float sum = 0;
    for (int i = range.first; i < range.second; ++i) {
      const float d = 1000.0f * (c.neutral[c.landmarks[size_t(i)]] - shift - ict.neutral[ict.landmarks[size_t(i)]]).norm();
      sum += d;
      all.push_back(d);
      if (range.first == 0) {
        const Vec3 e = 1000.0f * (c.neutral[c.landmarks[size_t(i)]] - shift - ict.neutral[ict.landmarks[size_t(i)]]);
        std::printf("  %d: %.1f (%.1f %.1f %.1f) spread %.1f\n", i, double(d), double(e.x()), double(e.y()), double(e.z()), double(placed.points[size_t(i)].spread_mm));
      }
    }
    const float mean = sum / static_cast<float>(range.second - range.first);
    std::printf("%-6s mean %.1f mm\n", name, static_cast<double>(mean));
    // Nose, eyes and lips: where ICT's points and dlib's agree. The brows
    // (ICT's upper edge, dlib ~6 mm lower) and the jaw (ICT's front of the
    // jaw, dlib's outline, further back) are the two conventions apart.
    if (range.first >= 27) {
      EXPECT_LT(mean, 4.0f) << name;
    }
  }
  std::vector<float> inner(all.begin() + 17, all.end()), jaw(all.begin(), all.begin() + 17);
  std::sort(inner.begin(), inner.end());
  std::sort(jaw.begin(), jaw.end());
  std::printf("inner 51 points: median %.1f mm; jaw contour: median %.1f mm\n", static_cast<double>(inner[25]),
              static_cast<double>(jaw[8]));
  EXPECT_LT(inner[25], 4.5f);
  EXPECT_NEAR(placed.eye_corners_mm, 1000.0f * (ict.neutral[ict.landmarks[45]] - ict.neutral[ict.landmarks[36]]).norm(), 5.0f);
}

// The geometric identity modes do what their names say, where they say.
TEST(GeometricIdentity, EachModeMovesItsFeatureByItsSize) {
  const Character& c = test::ict();
  const auto modes = rig::geometric_identity_modes(c);
  ASSERT_EQ(modes.size(), size_t(rig::kGeometricIdentityModes));
  auto lm = [&](int i) { return c.landmarks[size_t(i)]; };
  auto moved = [&](int mode, int point) { return Vec3(1000.0f * modes[size_t(mode)][lm(point)]); };  // mm
  // Eye spacing: each lid 2 mm out, the nose tip and the mouth still.
  EXPECT_NEAR(moved(3, 42).x(), 2.0f, 0.01f);
  EXPECT_NEAR(moved(3, 39).x(), -2.0f, 0.01f);
  EXPECT_EQ(moved(3, 30).norm(), 0.0f);
  EXPECT_EQ(moved(3, 51).norm(), 0.0f);
  // Face width: the outer eye corners 4% further apart; the midline stays.
  const float corners = (c.neutral[lm(45)] - c.neutral[lm(36)]).x();
  EXPECT_NEAR(1e-3f * (moved(0, 45).x() - moved(0, 36).x()), 0.04f * corners, 1e-6f);
  EXPECT_LT(std::abs(moved(0, 27).x()), 0.5f);
  // Jaw width moves the jaw line, not the eyes; chin length the chin, not the nose.
  EXPECT_GT(std::abs(moved(2, 6).x()), 1.0f);
  EXPECT_EQ(moved(2, 36).norm(), 0.0f);
  EXPECT_NEAR(moved(9, 8).y(), -4.0f, 0.01f);
  EXPECT_EQ(moved(9, 30).norm(), 0.0f);
  // The eyeballs follow their lids (datagen refits them on each face).
  const VertexRange& sclera = *c.find_part("sclera_left");
  EXPECT_NEAR(1000.0f * modes[3][sclera.first + sclera.count / 2].x(), 2.0f, 1.5f);
}

}  // namespace
}  // namespace fxr
