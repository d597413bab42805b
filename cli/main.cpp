// fxr: the single command-line entry point. Subcommands are thin: they parse
// flags, call the modules and report errors as one line with a non-zero exit.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "cli/data_commands.hpp"
#include "cli/retarget_commands.hpp"
#include "cli/train_commands.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/ict_import.hpp"
#include "core/image.hpp"
#include "render/blender_backend.hpp"
#include "render/face_renderer.hpp"
#include "render/sheet.hpp"

namespace {

using fxr::Error;
namespace fs = std::filesystem;

constexpr const char* kDefaultCharacter = "data/characters/ict.glb";

fxr::render::Pose parse_pose(const std::string& text) {
  double v[3];
  const char* p = text.data();
  const char* end = p + text.size();
  for (int i = 0; i < 3; ++i) {
    const auto [q, ec] = std::from_chars(p, end, v[i]);
    if (ec != std::errc() || !std::isfinite(v[i])) {
      throw Error("--pose: '" + text + "' is not YAW,PITCH,ROLL in degrees");
    }
    p = q;
    if (i < 2) {
      if (p == end || *p != ',') throw Error("--pose: '" + text + "' is not YAW,PITCH,ROLL in degrees");
      ++p;
    }
  }
  if (p != end) throw Error("--pose: '" + text + "' is not YAW,PITCH,ROLL in degrees");
  if (std::abs(v[0]) > 90 || std::abs(v[1]) > 90 || std::abs(v[2]) > 90) {
    throw Error("--pose: '" + text + "': each angle must be within [-90, 90] degrees");
  }
  return {v[0], v[1], v[2]};
}

struct ImportArgs {
  std::string ict, out = kDefaultCharacter, identity = "neutral";
  double sigma = 1.0;
  bool no_modes = false;
};

void run_import(const ImportArgs& a) {
  fxr::check_writable(a.out);
  const auto spec = fxr::parse_identity(a.identity, a.sigma);
  const auto t0 = std::chrono::steady_clock::now();
  const fxr::Character c = fxr::import_ict(a.ict, spec, !a.no_modes);
  fxr::save_character(c, a.out);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("wrote {}: {} vertices, {} triangles, {} blendshapes, {} identity modes, identity {} ({:.1f} s)",
               a.out, c.vertex_count(), c.triangles.size(), c.targets.size(), c.identity_modes.size(), c.identity, s);
}

struct InfoArgs {
  std::string character = kDefaultCharacter, max_delta;
  bool names = false;
};

void run_info(const InfoArgs& a) {
  const fxr::Character c = fxr::load_character(a.character);
  if (a.names) {
    for (const auto& t : c.targets) std::printf("%s\n", t.name.c_str());
    return;
  }
  auto max_delta = [](const fxr::SparseTarget& t) {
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

struct RenderArgs {
  std::string character = kDefaultCharacter, weights, pose = "0,0,0", out, landmarks, config, backend;
  int size = 0;
  uint64_t seed = 0;
  bool sheet = false, draw_landmarks = false, randomize = false;
  unsigned threads = 0;
  int columns = 10;
};

void run_render(const RenderArgs& a) {
  if (a.out.empty()) throw Error("render: -o/--output is required");
  fxr::check_writable(a.out);
  if (!a.landmarks.empty()) fxr::check_writable(a.landmarks);
  if (fs::path(a.out).extension() != ".png") throw Error(a.out + ": output must be a .png file");
  fxr::render::RenderConfig cfg;
  if (!a.config.empty()) cfg = fxr::render::load_render_config(a.config);
  if (a.size) {
    if (a.size < 16 || a.size > 8192) throw Error("--size: must be in [16, 8192]");
    cfg.width = cfg.height = a.size;
  } else if (a.sheet && a.config.empty()) {
    cfg.width = cfg.height = 192;  // tile size
  }
  if (a.threads) cfg.threads = a.threads;
  if (a.randomize) cfg.randomize.enabled = true;
  if (!a.backend.empty()) cfg.backend = a.backend;
  const fxr::Character c = fxr::load_character(a.character);
  const fxr::Weights w = fxr::parse_weights(c, a.weights);
  const fxr::render::Pose pose = parse_pose(a.pose);
  fxr::render::FaceRenderer renderer(c, cfg);
  std::unique_ptr<fxr::render::BlenderRenderer> blender;
  if (cfg.backend == "blender") {
    if (a.sheet) throw Error("--sheet: the contact sheet renders with the embree backend only");
    blender = std::make_unique<fxr::render::BlenderRenderer>(renderer, a.character);
  }
  if (a.sheet) {
    const auto t0 = std::chrono::steady_clock::now();
    const fxr::Image sheet = fxr::render::render_sheet(renderer, {a.columns, a.draw_landmarks, a.seed});
    fxr::write_png(sheet, a.out);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    spdlog::info("wrote {} ({}x{}, {} tiles of {}px, {:.1f} s)", a.out, sheet.width, sheet.height,
                 c.targets.size() + 7, cfg.width, s);
    return;
  }
  fxr::render::Frame f = blender ? std::move(blender->render({{w, pose, a.seed}})[0]) : renderer.render(w, pose, a.seed);
  if (!a.landmarks.empty()) {
    nlohmann::json j;
    j["image"] = fs::path(a.out).filename().string();
    j["width"] = cfg.width;
    j["height"] = cfg.height;
    j["pose"] = {pose.yaw_deg, pose.pitch_deg, pose.roll_deg};
    j["seed"] = a.seed;
    nlohmann::json weights = nlohmann::json::object();
    for (const auto& [k, v] : w) weights[c.targets[k].name] = v;
    j["weights"] = weights;
    j["convention"] = "pixels; the centre of pixel (i, j) is at (i, j)";
    for (int i = 0; i < fxr::kNumLandmarks; ++i) {
      j["landmarks"].push_back({f.landmarks.points[size_t(i)].x(), f.landmarks.points[size_t(i)].y()});
      j["visible"].push_back(f.landmarks.visible[size_t(i)] != 0);
      j["vertex"].push_back(f.landmarks.vertex[size_t(i)]);
    }
    fxr::write_file_atomic(a.landmarks, j.dump(2) + "\n");
  }
  if (a.draw_landmarks) fxr::draw_points(f.image, f.landmarks.points, f.landmarks.visible, std::max(1, cfg.width / 200));
  fxr::write_png(f.image, a.out);
  spdlog::info("wrote {}", a.out);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fxr: facial-expression retargeting from a single character.\n"
               "Import a rigged character, render it (Embree or headless Blender), generate a\n"
               "synthetic dataset, train a landmarks-to-blendshapes network, export it to ONNX,\n"
               "and drive the character from video (retarget, evaluate)."};
  app.require_subcommand(1);
  // Log lines go to stderr; stdout carries only data (`character info --names`).
  spdlog::set_default_logger(spdlog::stderr_color_mt("fxr"));
  spdlog::set_pattern("[%H:%M:%S] %v");

  auto* character = app.add_subcommand("character", "Character files (import, info)");
  character->require_subcommand(1);
  ImportArgs ia;
  auto* imp = character->add_subcommand("import", "Import ICT-FaceKit into an fxr character (.glb)");
  imp->add_option("--ict", ia.ict, "ICT-FaceKit clone directory (or its FaceXModel/) or the .tar.xz archive")
      ->required();
  imp->add_option("-o,--output", ia.out, "Output glTF binary")->capture_default_str();
  imp->add_option("--identity", ia.identity,
                  "Face to build: 'neutral' (generic mean face), N (identity mode N at\n"
                  "coefficient 1, 0-99), 'random:SEED' (c_i ~ N(0, sigma) from SEED), or an\n"
                  "ICT coefficient .json file (its identity_coefficients)")
      ->capture_default_str();
  imp->add_option("--identity-sigma", ia.sigma, "Standard deviation for random identities")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 5.0));
  imp->add_flag("--no-identity-modes", ia.no_modes,
                "Leave out ICT's 100 identity modes (datagen needs them to draw new faces; ~30 MB)");
  imp->callback([&] { run_import(ia); });
  InfoArgs info_args;
  auto* info = character->add_subcommand("info", "Summarise a character file (blendshapes, parts)");
  info->add_option("character", info_args.character, "Character .glb")->capture_default_str();
  info->add_flag("--names", info_args.names, "Print only the blendshape names, one a line, in file order");
  info->add_option("--max-delta", info_args.max_delta, "Print only the largest displacement (m) of this blendshape");
  info->callback([&] { run_info(info_args); });

  RenderArgs ra;
  auto* render = app.add_subcommand("render", "Render the character with blendshape weights and a head pose");
  render->add_option("--character", ra.character, "Character .glb made by `fxr character import`")
      ->capture_default_str();
  render->add_option("--weights", ra.weights,
                     "Blendshape weights NAME=VALUE,... each in [0,1] (others 0), e.g.\n"
                     "jawOpen=0.8,mouthSmileLeft=0.5");
  render->add_option("--pose", ra.pose,
                     "Head pose YAW,PITCH,ROLL in degrees (write --pose=-30,0,0 for a leading minus).\n"
                     "yaw>0 turns the face to the image's right, pitch>0 chin up, roll>0\n"
                     "counter-clockwise in the image")
      ->capture_default_str();
  render->add_option("--size", ra.size, "Image width and height in pixels (default: config, 512; sheet tiles 192)");
  render->add_option("-o,--output", ra.out, "Output .png")->required();
  render->add_option("--landmarks", ra.landmarks,
                     "Also write the 68 projected landmarks (pixels, visibility, vertex ids) as JSON");
  render->add_option("--seed", ra.seed, "Seed for light, skin tone and background randomisation")
      ->capture_default_str();
  render->add_flag("--randomize", ra.randomize, "Randomise light, skin tone and background from --seed");
  render->add_option("--config", ra.config, "Render config YAML (see configs/render.yaml)");
  render->add_option("--threads", ra.threads, "Render threads (default: config, 0 = all cores)");
  render->add_option("--backend", ra.backend, "embree (built-in ray tracer) | blender (headless Blender, Cycles)")
      ->check(CLI::IsMember({"embree", "blender"}));
  render->add_flag("--sheet", ra.sheet,
                   "Render a contact sheet: every blendshape at weight 1, then neutral head poses");
  render->add_option("--columns", ra.columns, "Contact sheet columns")->capture_default_str()->check(CLI::Range(1, 64));
  render->add_flag("--draw-landmarks", ra.draw_landmarks,
                   "Draw the landmarks on the image (green visible, red hidden)");
  render->callback([&] { run_render(ra); });
  const fxr::cli::DataCommands data_commands(app);
  const fxr::cli::TrainCommands train_commands(app);
  const fxr::cli::RetargetCommands retarget_commands(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    std::fprintf(stderr, "fxr: error: %s (see --help)\n", e.what());
    return e.get_exit_code();
  } catch (const fxr::Error& e) {
    std::fprintf(stderr, "fxr: error: %s\n", e.what());
    return 1;
  } catch (const fxr::InternalError& e) {
    std::fprintf(stderr, "fxr: internal error (a bug in fxr; please report it): %s\n", e.what());
    return 70;  // EX_SOFTWARE
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fxr: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
