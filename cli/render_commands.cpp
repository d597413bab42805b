#include "cli/render_commands.hpp"

#include <spdlog/spdlog.h>

#include <charconv>
#include <chrono>
#include <cmath>

#include "cli/flags.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/image.hpp"
#include "core/resources.hpp"
#include "render/blender_backend.hpp"
#include "render/face_renderer.hpp"
#include "render/sheet.hpp"

namespace fxr::cli {
namespace {

namespace fs = std::filesystem;

render::Pose parse_pose(const std::string& text) {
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
  check_writable(a.out);
  if (!a.landmarks.empty()) check_writable(a.landmarks);
  if (fs::path(a.out).extension() != ".png") throw Error(a.out + ": output must be a .png file");
  render::RenderConfig cfg;
  if (!a.config.empty()) cfg = render::load_render_config(a.config);
  if (a.size) {
    if (a.size < 16 || a.size > 8192) throw Error("--size: must be in [16, 8192]");
    cfg.width = cfg.height = a.size;
  } else if (a.sheet && a.config.empty()) {
    cfg.width = cfg.height = 192;  // tile size
  }
  if (a.threads) cfg.threads = a.threads;
  if (a.randomize) cfg.randomize.enabled = true;
  if (!a.backend.empty()) cfg.backend = a.backend;
  const Character c = load_character(a.character);
  const Weights w = parse_weights(c, a.weights);
  const render::Pose pose = parse_pose(a.pose);
  render::FaceRenderer renderer(c, cfg);
  std::unique_ptr<render::BlenderRenderer> blender;
  if (cfg.backend == "blender") {
    if (a.sheet) throw Error("--sheet: the contact sheet renders with the embree backend only");
    blender = std::make_unique<render::BlenderRenderer>(renderer, a.character);
  }
  if (a.sheet) {
    const auto t0 = std::chrono::steady_clock::now();
    const Image sheet = render::render_sheet(renderer, {a.columns, a.draw_landmarks, a.seed});
    write_png(sheet, a.out);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    spdlog::info("wrote {} ({}x{}, {} tiles of {}px, {:.1f} s)", a.out, sheet.width, sheet.height,
                 c.targets.size() + 7, cfg.width, s);
    return;
  }
  render::Frame f = blender ? std::move(blender->render({{w, pose, a.seed}})[0]) : renderer.render(w, pose, a.seed);
  if (!a.landmarks.empty()) {
    write_file_atomic(a.landmarks, render::landmarks_json(f, c, w, pose, a.seed, fs::path(a.out).filename().string()));
  }
  if (a.draw_landmarks) draw_points(f.image, f.landmarks.points, f.landmarks.visible, std::max(1, cfg.width / 200));
  write_png(f.image, a.out);
  spdlog::info("wrote {}", a.out);
}

}  // namespace

struct RenderCommands::Args : RenderArgs {};

RenderCommands::RenderCommands(CLI::App& app) : args_(std::make_unique<Args>()) {
  RenderArgs& a = *args_;
  auto* render = app.add_subcommand("render", "Render the character with blendshape weights and a head pose");
  render->add_option("--character", a.character, "Character .glb made by `fxr character import`")
      ->capture_default_str();
  render->add_option("--weights", a.weights,
                     "Blendshape weights NAME=VALUE,... each in [0,1] (others 0), e.g.\n"
                     "jawOpen=0.8,mouthSmileLeft=0.5");
  render->add_option("--pose", a.pose,
                     "Head pose YAW,PITCH,ROLL in degrees (write --pose=-30,0,0 for a leading minus).\n"
                     "yaw>0 turns the face to the image's right, pitch>0 chin up, roll>0\n"
                     "counter-clockwise in the image")
      ->capture_default_str();
  render->add_option("--size", a.size, "Image width and height in pixels (default: config, 512; sheet tiles 192)")
      ->check(whole_number(16, 8192));
  render->add_option("-o,--output", a.out, "Output .png")->required();
  render->add_option("--landmarks", a.landmarks,
                     "Also write the 68 projected landmarks (pixels, visibility, vertex ids) as JSON");
  render->add_option("--seed", a.seed, "Seed for light, skin tone and background randomisation")
      ->capture_default_str()
      ->check(whole_number(0));
  render->add_flag("--randomize", a.randomize, "Randomise light, skin tone and background from --seed");
  render->add_option("--config", a.config, "Render config YAML (see configs/render.yaml)");
  render->add_option("--threads", a.threads, "Render threads (default: config, 0 = all cores)")->check(whole_number(0, 1024));
  render->add_option("--backend", a.backend, "embree (built-in ray tracer) | blender (headless Blender, Cycles)")
      ->check(CLI::IsMember({"embree", "blender"}));
  render->add_flag("--sheet", a.sheet,
                   "Render a contact sheet: every blendshape at weight 1, then neutral head poses");
  render->add_option("--columns", a.columns, "Contact sheet columns")->capture_default_str()->check(whole_number(1, 64));
  render->add_flag("--draw-landmarks", a.draw_landmarks,
                   "Draw the landmarks on the image (green visible, red hidden)");
  render->callback([&] { run_render(a); });
}

RenderCommands::~RenderCommands() = default;

}  // namespace fxr::cli
