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
#include "rig/landmarks.hpp"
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
  EXPECT_EQ(parts, (std::vector<std::string>{"face", "skin", "mouth_socket", "mouth_socket_2", "mouth_socket_3",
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
    std::printf("%-6s mean %.1f mm\n", name, static_cast<double>(sum / static_cast<float>(range.second - range.first)));
  }
  std::sort(all.begin(), all.end());
  std::printf("median %.1f mm, worst %.1f mm\n", static_cast<double>(all[34]), static_cast<double>(all.back()));
  EXPECT_LT(all[34], 5.0f);
  EXPECT_NEAR(placed.eye_corners_mm, 1000.0f * (ict.neutral[ict.landmarks[45]] - ict.neutral[ict.landmarks[36]]).norm(), 5.0f);
}

}  // namespace
}  // namespace fxr
