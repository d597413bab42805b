// The character file: import -> glb -> load round trip, identities, bad files.
#include <gtest/gtest.h>

#include <fstream>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/ict_import.hpp"
#include "test_util.hpp"

namespace fxr {
namespace {

namespace fs = std::filesystem;

void expect_same_character(const Character& a, const Character& b) {
  ASSERT_EQ(a.neutral, b.neutral);
  ASSERT_EQ(a.triangles, b.triangles);
  ASSERT_EQ(a.targets.size(), b.targets.size());
  for (size_t k = 0; k < a.targets.size(); ++k) {
    EXPECT_EQ(a.targets[k].name, b.targets[k].name);
    EXPECT_EQ(a.targets[k].indices, b.targets[k].indices) << a.targets[k].name;
    EXPECT_EQ(a.targets[k].deltas, b.targets[k].deltas) << a.targets[k].name;
  }
  EXPECT_EQ(a.landmarks, b.landmarks);
  EXPECT_EQ(a.jaw_right_substitutes, b.jaw_right_substitutes);
  EXPECT_EQ(a.jaw_left_substitutes, b.jaw_left_substitutes);
  ASSERT_EQ(a.parts.size(), b.parts.size());
  for (size_t i = 0; i < a.parts.size(); ++i) {
    EXPECT_EQ(a.parts[i].name, b.parts[i].name);
    EXPECT_EQ(a.parts[i].first, b.parts[i].first);
    EXPECT_EQ(a.parts[i].count, b.parts[i].count);
    EXPECT_EQ(a.parts[i].base_color_texture, b.parts[i].base_color_texture);
    EXPECT_EQ(a.parts[i].normal_texture, b.parts[i].normal_texture);
  }
  EXPECT_EQ(a.uvs, b.uvs);
  ASSERT_EQ(a.textures.size(), b.textures.size());
  for (size_t i = 0; i < a.textures.size(); ++i) {
    EXPECT_EQ(a.textures[i].mime, b.textures[i].mime);
    EXPECT_EQ(a.textures[i].bytes, b.textures[i].bytes);
  }
  for (size_t s = 0; s < 2; ++s) {
    EXPECT_EQ(a.eyes[s].centre, b.eyes[s].centre);
    EXPECT_EQ(a.eyes[s].radius, b.eyes[s].radius);
  }
  EXPECT_EQ(a.head_centre, b.head_centre);
  EXPECT_EQ(a.identity, b.identity);
  EXPECT_EQ(a.identity_coefficients, b.identity_coefficients);
  EXPECT_EQ(a.identity_modes, b.identity_modes);
}

TEST(Gltf, ImportSaveLoadRoundTripIsExact) {
  const Character imported = import_ict(test::kIctArchive, {}, true);
  ASSERT_EQ(imported.identity_modes.size(), 100u);
  const fs::path file = test::tmp_dir() / "roundtrip.glb";
  save_character(imported, file);
  const Character loaded = load_character(file);
  expect_same_character(imported, loaded);
  // The deltas are the OBJ differences: jawOpen moves the chin down by centimetres.
  const auto& jaw = loaded.targets[*loaded.find_target("jawOpen")];
  float max_drop = 0;
  for (const auto& d : jaw.deltas) max_drop = std::max(max_drop, -d.y());
  EXPECT_GT(max_drop, 0.01f);
  EXPECT_LT(max_drop, 0.05f);
  // Same character, same bytes.
  EXPECT_EQ(character_to_glb(imported), character_to_glb(loaded));
  EXPECT_EQ(read_file(file), character_to_glb(test::ict())) << "CLI import and library import differ";
}

TEST(Gltf, TexturesAndTheirCoordinatesRoundTripAsTheyAre) {
  const std::string base = test::halves_png(16, 8, {200, 40, 40}, {40, 40, 200});
  const std::string normal = test::halves_png(4, 4, {128, 128, 255}, {218, 128, 218});
  const Character c = test::textured_ict(base, normal);
  const fs::path file = test::tmp_dir() / "textured.glb";
  save_character(c, file);
  const Character back = load_character(file);
  expect_same_character(c, back);
  ASSERT_EQ(back.textures.size(), 2u);
  EXPECT_EQ(back.textures[0].bytes, base);  // the bytes the file was given, not re-encoded
  EXPECT_EQ(back.parts[0].name, "face");
  EXPECT_EQ(back.parts[0].base_color_texture, 0);
  EXPECT_EQ(back.parts[0].normal_texture, 1);
  EXPECT_EQ(character_to_glb(back), character_to_glb(c));
  // An untextured character's file is what it was (datasets name it by hash).
  EXPECT_EQ(character_to_glb(test::ict()), read_file(test::kCharacterFile));
  // A part naming a texture the character lacks, or texture coordinates of the wrong count, are refused.
  Character bad = c;
  bad.parts[3].normal_texture = 7;
  EXPECT_NE(test::error_of([&] { bad.validate(); }).find("names a missing texture"), std::string::npos);
  bad = c;
  bad.uvs.pop_back();
  EXPECT_EQ(test::error_of([&] { bad.validate(); }), "texture coordinates are not one per vertex");
}

TEST(Gltf, CoefficientFileEqualsTheSameModeAndModesChangeTheFace) {
  const fs::path json = test::tmp_dir() / "mode3.json";
  std::string coeffs = "{\"identity_coefficients\": [";
  for (int i = 0; i < 100; ++i) coeffs += std::string(i ? "," : "") + (i == 3 ? "1.0" : "0.0");
  std::ofstream(json) << coeffs << "]}";
  IdentitySpec from_file = parse_identity(json.string());
  const Character a = import_ict(test::kIctArchive, from_file);
  const Character b = import_ict(test::kIctArchive, parse_identity("3"));
  EXPECT_EQ(a.neutral, b.neutral);
  const Character& generic = test::ict();
  float max_move = 0;
  for (size_t v = 0; v < generic.vertex_count(); ++v) max_move = std::max(max_move, (a.neutral[v] - generic.neutral[v]).norm());
  EXPECT_GT(max_move, 0.001f) << "identity mode 3 should change the face by millimetres";
  EXPECT_EQ(a.targets[0].deltas, generic.targets[0].deltas) << "expressions stay the generic deltas";
  // The modes carried in the generic character rebuild the same face.
  std::vector<double> c3(100, 0.0);
  c3[3] = 1.0;
  const std::vector<Vec3> rebuilt = identity_face(generic, c3);
  float worst = 0;
  for (size_t v = 0; v < rebuilt.size(); ++v) worst = std::max(worst, (rebuilt[v] - a.neutral[v]).norm());
  EXPECT_LT(worst, 1e-6f) << "identity_face(mode 3) vs imported --identity 3";
}

TEST(Gltf, RandomIdentityIsDeterministicBySeed) {
  const Character a = import_ict(test::kIctArchive, parse_identity("random:11"));
  const Character b = import_ict(test::kIctArchive, parse_identity("random:11"));
  EXPECT_EQ(character_to_glb(a), character_to_glb(b));
  const Character c = import_ict(test::kIctArchive, parse_identity("random:12"));
  EXPECT_NE(a.neutral, c.neutral);
  EXPECT_EQ(a.identity_coefficients.size(), 100u);
}

TEST(Gltf, ClonedDirectoryImportsLikeTheArchive) {
  const fs::path dir = test::tmp_dir() / "ict-clone";
  fs::remove_all(dir);
  fs::create_directories(dir);
  // Only what the importer reads (the full clone is 417 MB).
  const std::string cmd = "tar -xJf '" + test::kIctArchive.string() + "' -C '" + dir.string() +
                          "' --strip-components=1 --wildcards '*/README.md' '*/FaceXModel/vertex_indices.json' "
                          "'*/FaceXModel/generic_neutral_mesh.obj' '*/FaceXModel/[a-hj-z]*.obj'";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const Character from_dir = import_ict(dir, {});
  const Character from_model_dir = import_ict(dir / "FaceXModel", {});
  const std::string from_archive = character_to_glb(import_ict(test::kIctArchive, {}));
  EXPECT_EQ(character_to_glb(from_dir), from_archive);
  EXPECT_EQ(character_to_glb(from_model_dir), from_archive);

  // A corrupt OBJ is named with its line; a truncated one by its vertex count;
  // a missing one by its name.
  auto error_of_import = [&] { return test::error_of([&] { import_ict(dir, {}); }); };
  const fs::path jaw = dir / "FaceXModel" / "jawOpen.obj";
  const std::string good = read_file(jaw);
  write_file_atomic(jaw, good.substr(0, good.size() / 2) + "\nv 1.0 oops 2.0\n");
  EXPECT_NE(error_of_import().find("jawOpen.obj:"), std::string::npos) << error_of_import();
  EXPECT_NE(error_of_import().find("malformed vertex line"), std::string::npos) << error_of_import();
  write_file_atomic(jaw, good.substr(0, good.rfind('\n', good.size() / 8) + 1));  // whole lines; vertices come first
  EXPECT_NE(error_of_import().find("jawOpen.obj: "), std::string::npos) << error_of_import();
  EXPECT_NE(error_of_import().find("the neutral has 26719"), std::string::npos) << error_of_import();
  fs::remove(jaw);
  EXPECT_NE(error_of_import().find("lacks jawOpen.obj"), std::string::npos) << error_of_import();
  fs::remove_all(dir);
}

using test::error_of;

TEST(Gltf, BadSourcesAndFilesGiveOneClearError) {
  const fs::path tmp = test::tmp_dir();
  EXPECT_EQ(error_of([] { import_ict("/nonexistent/ict.tar.xz", {}); }),
            "/nonexistent/ict.tar.xz: no such file or directory");
  const fs::path junk = tmp / "junk.tar.xz";
  std::ofstream(junk) << "this is not an archive";
  EXPECT_NE(error_of([&] { import_ict(junk, {}); }).find("junk.tar.xz: not a readable archive"), std::string::npos);
  EXPECT_NE(error_of([&] { import_ict(tmp, {}); }).find("not an ICT-FaceKit directory"), std::string::npos);

  EXPECT_EQ(error_of([] { load_character("/nonexistent/c.glb"); }), "/nonexistent/c.glb: no such file");
  const std::string bytes = read_file(test::kCharacterFile);
  const fs::path truncated = tmp / "truncated.glb";
  write_file_atomic(truncated, bytes.substr(0, bytes.size() / 2));
  EXPECT_NE(error_of([&] { load_character(truncated); }).find("truncated.glb: not a valid glTF file"), std::string::npos);

  // A valid glTF with one triangle and no morph targets.
  const fs::path plain = tmp / "plain.gltf";
  std::ofstream(plain) << R"({"asset":{"version":"2.0"},
    "buffers":[{"byteLength":48,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAEAAAACAAAA"}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":12}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5125,"count":3,"type":"SCALAR"}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],
    "nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0})";
  EXPECT_EQ(error_of([&] { load_character(plain); }), plain.string() + ": mesh has no morph targets (blendshapes)");
}

}  // namespace
}  // namespace fxr
