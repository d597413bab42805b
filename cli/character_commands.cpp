#include "cli/character_commands.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "cli/flags.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/ict_import.hpp"
#include "core/resources.hpp"

namespace fxr::cli {
namespace {

struct ImportArgs {
  std::string ict, out = kDefaultCharacter, identity = "neutral";
  double sigma = 1.0;
  bool no_modes = false;
};

void run_import(const ImportArgs& a) {
  check_writable(a.out);
  const auto spec = parse_identity(a.identity, a.sigma);
  const auto t0 = std::chrono::steady_clock::now();
  const Character c = import_ict(a.ict, spec, !a.no_modes);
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
}

}  // namespace

struct CharacterCommands::Args {
  ImportArgs import;
  InfoArgs info;
};

CharacterCommands::CharacterCommands(CLI::App& app) : args_(std::make_unique<Args>()) {
  Args& a = *args_;
  auto* character = app.add_subcommand("character", "Character files (import, info)");
  character->require_subcommand(1);
  auto* imp = character->add_subcommand("import", "Import ICT-FaceKit into an fxr character (.glb)");
  imp->add_option("--ict", a.import.ict, "ICT-FaceKit clone directory (or its FaceXModel/) or the .tar.xz archive")
      ->required();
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
                "Leave out ICT's 100 identity modes (datagen needs them to draw new faces; ~30 MB)");
  imp->callback([&] { run_import(a.import); });
  auto* info = character->add_subcommand("info", "Summarise a character file (blendshapes, parts)");
  info->add_option("character", a.info.character, "Character .glb")->capture_default_str();
  info->add_flag("--names", a.info.names, "Print only the blendshape names, one a line, in file order");
  info->add_option("--max-delta", a.info.max_delta, "Print only the largest displacement (m) of this blendshape");
  info->callback([&] { run_info(a.info); });

}

CharacterCommands::~CharacterCommands() = default;

}  // namespace fxr::cli
