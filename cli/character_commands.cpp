#include "cli/character_commands.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <optional>

#include "cli/flags.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_import.hpp"
#include "core/gltf_io.hpp"
#include "core/ict_import.hpp"
#include "core/image.hpp"
#include "core/resources.hpp"
#include "face/detector.hpp"
#include "rig/identity.hpp"
#include "rig/landmarks.hpp"
#include "rig/skin.hpp"

namespace fxr::cli {
namespace {

struct ImportArgs {
  std::string ict, gltf, out = kDefaultCharacter, identity = "neutral", names, landmarks, preview;
  std::vector<std::string> meshes;
  double sigma = 1.0;
  bool no_modes = false;
};

// Landmark overrides, the preview, and what the placement found, for a
// character whose landmarks fxr placed (or that the user corrects). The
// preview reuses the placement's dlib model when there is one (~0.7 s to load).
void finish_landmarks(Character& c, const std::string& overrides, const std::string& preview,
                      const rig::Placement* placed, const face::LandmarkPredictor* predictor) {
  if (placed) {
    float worst = 0;
    size_t at = 0;
    for (size_t i = 0; i < kNumLandmarks; ++i) {
      if (placed->points[i].spread_mm > worst) worst = placed->points[i].spread_mm, at = i;
    }
    spdlog::info("landmarks: dlib found the face in {} of {} renders; outer eye corners {:.0f} mm apart; "
                 "largest spread across views {:.1f} mm (point {}){}",
                 placed->faces, placed->views, placed->eye_corners_mm, worst, at,
                 placed->eyes_from_lids ? "; eyeballs placed behind the lids (no eye meshes)" : "");
  }
  if (!overrides.empty()) {
    const int n = rig::apply_landmark_overrides(c, overrides);
    c.validate();
    spdlog::info("{}: {} points set", overrides, n);
  }
  if (!preview.empty()) {
    std::optional<face::LandmarkPredictor> own;
    if (!predictor) predictor = &own.emplace();
    write_png(rig::landmark_preview(c, *predictor, 384, 0), preview);
    spdlog::info("wrote {} (green: the character's landmarks, red: hidden, blue: dlib on the render)", preview);
  }
}

void run_import(const ImportArgs& a) {
  check_writable(a.out);
  if (a.ict.empty() == a.gltf.empty()) throw Error("character import: give --ict DIR|ARCHIVE or --gltf FILE (one)");
  if (!a.preview.empty()) check_writable(a.preview);
  const auto t0 = std::chrono::steady_clock::now();
  Character c;
  if (!a.gltf.empty()) {
    require_file(a.gltf, "--gltf");
    GltfImportOptions o;
    o.meshes = a.meshes;
    if (!a.names.empty()) {
      require_file(a.names, "--names");
      o.names = load_name_map(a.names);
    }
    GltfImportReport report;
    c = import_gltf(a.gltf, o, report);
    for (const auto& p : report.parts) spdlog::info("part {}", p);
    for (const auto& n : report.notes) spdlog::info("{}", n);
    std::string driven, ignored, missing;
    for (const auto& [from, to] : report.driven) driven += (driven.empty() ? "" : ", ") + (from == to ? to : from + "->" + to);
    for (const auto& n : report.ignored) ignored += (ignored.empty() ? "" : ", ") + n;
    for (const auto& n : report.missing) missing += (missing.empty() ? "" : ", ") + n;
    spdlog::info("{} targets fxr drives: {}", report.driven.size(), driven);
    if (!report.ignored.empty()) spdlog::info("{} targets left out (no fxr name; map them with --names): {}", report.ignored.size(), ignored);
    if (!report.missing.empty()) spdlog::info("{} ARKit shapes the character lacks: {}", report.missing.size(), missing);
    const face::LandmarkPredictor predictor;
    const rig::Placement placed = rig::place_landmarks(c, predictor, 0);
    finish_landmarks(c, a.landmarks, a.preview, &placed, &predictor);
    if (!a.no_modes) c.identity_modes = rig::geometric_identity_modes(c);
  } else {
    if (!a.meshes.empty() || !a.names.empty()) throw Error("--mesh and --names are for --gltf");
    c = import_ict(a.ict, parse_identity(a.identity, a.sigma), !a.no_modes);
    finish_landmarks(c, a.landmarks, a.preview, nullptr, nullptr);
  }
  save_character(c, a.out);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("wrote {}: {} vertices, {} triangles, {} blendshapes, {} identity modes, identity {} ({:.1f} s)",
               a.out, c.vertex_count(), c.triangles.size(), c.targets.size(), c.identity_modes.size(), c.identity, s);
}

struct InfoArgs {
  std::string character = kDefaultCharacter, max_delta;
  bool names = false;
};

void run_info(const InfoArgs& a) {
  const Character c = load_character(a.character);
  if (a.names) {
    for (const auto& t : c.targets) std::printf("%s\n", t.name.c_str());
    return;
  }
  auto max_delta = [](const SparseTarget& t) {
    float m = 0;
    for (const auto& d : t.deltas) m = std::max(m, d.norm());
    return m;
  };
  if (!a.max_delta.empty()) {
    const auto k = c.find_target(a.max_delta);
    if (!k) throw Error("--max-delta: unknown blendshape '" + a.max_delta + "'");
    std::printf("%.6f\n", static_cast<double>(max_delta(c.targets[*k])));
    return;
  }
  std::printf("%s: %zu vertices, %zu triangles, identity %s\n", a.character.c_str(), c.vertex_count(),
              c.triangles.size(), c.identity.c_str());
  std::printf("%zu blendshapes (vertices moved, largest displacement in mm):\n", c.targets.size());
  for (const auto& t : c.targets) {
    std::printf("  %-20s %6zu  %6.2f\n", t.name.c_str(), t.indices.size(), 1000.0 * static_cast<double>(max_delta(t)));
  }
  std::printf("identity modes: %zu\n", c.identity_modes.size());
  std::printf("parts:");
  for (const auto& p : c.parts) std::printf(" %s[%u+%u]", p.name.c_str(), p.first, p.count);
  std::printf("\n");
  std::printf("textures: %zu\n", c.textures.size());
  for (size_t i = 0; i < c.textures.size(); ++i) {
    std::string uses;
    for (const auto& p : c.parts) {
      if (p.base_color_texture == static_cast<int>(i)) uses += " " + p.name + " (base colour)";
      if (p.normal_texture == static_cast<int>(i)) uses += " " + p.name + " (normal map)";
    }
    std::printf("  %zu: %s, %zu bytes:%s\n", i, c.textures[i].mime.c_str(), c.textures[i].bytes.size(), uses.c_str());
  }
}

struct LandmarksArgs {
  std::string character, out, landmarks, preview;
  bool place = false;
};

void run_landmarks(const LandmarksArgs& a) {
  if (a.out.empty() && !a.landmarks.empty()) throw Error("--landmarks changes the character: give -o OUT.glb");
  if (a.out.empty() && a.place) throw Error("--place changes the character: give -o OUT.glb");
  if (!a.out.empty()) check_writable(a.out);
  if (!a.preview.empty()) check_writable(a.preview);
  Character c = load_character(a.character);
  std::optional<face::LandmarkPredictor> predictor;
  std::optional<rig::Placement> placed;
  if (a.place) placed = rig::place_landmarks(c, predictor.emplace(), 0);
  finish_landmarks(c, a.landmarks, a.preview, placed ? &*placed : nullptr, predictor ? &*predictor : nullptr);
  if (a.out.empty()) {
    for (size_t i = 0; i < kNumLandmarks; ++i) std::printf("%zu %u\n", i, c.landmarks[i]);
    return;
  }
  save_character(c, a.out);
  spdlog::info("wrote {}", a.out);
}

struct SkinArgs {
  std::string character, out;
  rig::SkinOptions options;
};

void run_skin(const SkinArgs& a) {
  check_writable(a.out);
  const auto t0 = std::chrono::steady_clock::now();
  const Character c = rig::with_painted_skin(load_character(a.character), a.options);
  save_character(c, a.out);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("wrote {}: skin painted at {}x{} (seed {}), base colour {} KB, normal map {} KB ({:.1f} s)", a.out,
               a.options.width, a.options.height, a.options.seed, c.textures[0].bytes.size() / 1024,
               c.textures[1].bytes.size() / 1024, s);
}

}  // namespace

struct CharacterCommands::Args {
  ImportArgs import;
  InfoArgs info;
  LandmarksArgs landmarks;
  SkinArgs skin;
};

CharacterCommands::CharacterCommands(CLI::App& app) : args_(std::make_unique<Args>()) {
  Args& a = *args_;
  auto* character = app.add_subcommand("character", "Character files (import, info, landmarks, skin)");
  character->require_subcommand(1);
  auto* imp = character->add_subcommand(
      "import", "Import ICT-FaceKit, or any glTF/GLB/VRM head with morph targets, into an fxr character (.glb)");
  imp->add_option("--ict", a.import.ict, "ICT-FaceKit clone directory (or its FaceXModel/) or the .tar.xz archive");
  imp->add_option("--gltf", a.import.gltf,
                  "A glTF (.glb, .gltf, .vrm) head whose morph targets follow ARKit's names (or ICT's _L/_R, or "
                  "--names): its meshes become parts, the 68 landmarks are found by dlib on renders of it");
  imp->add_option("--mesh", a.import.meshes, "With --gltf: a node or mesh to keep (repeat; default: every mesh)");
  imp->add_option("--names", a.import.names,
                  "With --gltf: YAML map from the file's target names to fxr (ARKit) names; null leaves one out");
  imp->add_option("--landmarks", a.import.landmarks,
                  "JSON overriding points by vertex id: {\"landmarks\": {\"30\": 1234}, \"jaw_right_substitutes\": {...}}");
  imp->add_option("--preview", a.import.preview, "PNG of three views with the landmarks drawn (and dlib's)");
  imp->add_option("-o,--output", a.import.out, "Output glTF binary")->capture_default_str();
  imp->add_option("--identity", a.import.identity,
                  "Face to build: 'neutral' (generic mean face), N (identity mode N at\n"
                  "coefficient 1, 0-99), 'random:SEED' (c_i ~ N(0, sigma) from SEED), or an\n"
                  "ICT coefficient .json file (its identity_coefficients)")
      ->capture_default_str();
  imp->add_option("--identity-sigma", a.import.sigma, "Standard deviation for random identities")
      ->capture_default_str()
      ->check(number(0, 5));
  imp->add_flag("--no-identity-modes", a.import.no_modes,
                "Leave out the identity modes datagen draws new faces from: ICT's 100 (~30 MB), or for --gltf "
                "fxr's 12 geometric ones (face and jaw width, eye spacing, nose, mouth, brows, ...)");
  imp->callback([&] { run_import(a.import); });
  auto* info = character->add_subcommand("info", "Summarise a character file (blendshapes, parts)");
  info->add_option("character", a.info.character, "Character .glb")->capture_default_str();
  info->add_flag("--names", a.info.names, "Print only the blendshape names, one a line, in file order");
  info->add_option("--max-delta", a.info.max_delta, "Print only the largest displacement (m) of this blendshape");
  info->callback([&] { run_info(a.info); });
  auto* lm = character->add_subcommand("landmarks", "A character's 68 landmark vertices: print, draw, re-place or override them");
  lm->add_option("character", a.landmarks.character, "Character .glb")->required();
  lm->add_option("-o,--output", a.landmarks.out, "Write the character with the changed landmarks here");
  lm->add_flag("--place", a.landmarks.place, "Find them again with dlib on renders (as --gltf import does)");
  lm->add_option("--landmarks", a.landmarks.landmarks, "JSON overriding points by vertex id (see import --landmarks)");
  lm->add_option("--preview", a.landmarks.preview, "PNG of three views with the landmarks drawn (and dlib's)");
  lm->callback([&] { run_landmarks(a.landmarks); });
  auto* skin = character->add_subcommand(
      "skin", "Paint a skin texture and normal map on a character without textures (ICT): mottling, redness, pores, brow strands");
  skin->add_option("character", a.skin.character, "Character .glb")->required();
  skin->add_option("-o,--output", a.skin.out, "Write the painted character here")->required();
  skin->add_option("--seed", a.skin.options.seed, "Seed of the skin's noise")->capture_default_str()->check(whole_number(0));
  skin->add_option("--width", a.skin.options.width, "Texels around the head")->capture_default_str()->check(whole_number(64, 8192));
  skin->add_option("--height", a.skin.options.height, "Texels from the head's top to the neck")->capture_default_str()->check(whole_number(64, 8192));
  skin->add_option("--mottling", a.skin.options.mottling, "Relative colour variation over ~2 cm and ~6 mm")
      ->capture_default_str()->check(number(0, 1));
  skin->add_option("--redness", a.skin.options.redness, "Extra red about the nose tip and cheeks")
      ->capture_default_str()->check(number(0, 1));
  skin->add_option("--pores", a.skin.options.pores, "Relative colour variation at ~0.5 mm")
      ->capture_default_str()->check(number(0, 1));
  skin->add_option("--strands", a.skin.options.strands, "Relative colour variation of the brows' strands")
      ->capture_default_str()->check(number(0, 1));
  skin->add_option("--relief", a.skin.options.relief, "Normal map strength (0: a flat map)")
      ->capture_default_str()->check(number(0, 4));
  skin->callback([&] { run_skin(a.skin); });

}

CharacterCommands::~CharacterCommands() = default;

}  // namespace fxr::cli
