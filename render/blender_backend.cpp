#include "render/blender_backend.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "render/blender_script.hpp"

namespace fxr::render {
namespace fs = std::filesystem;
namespace {

fs::path find_executable(const std::string& name) {
  auto runnable = [](const fs::path& p) { return fs::is_regular_file(p) && ::access(p.c_str(), X_OK) == 0; };
  if (name.find('/') != std::string::npos) {
    if (runnable(name)) return name;
    throw Error("blender backend: " + name + " is not an executable file (render.blender.executable)");
  }
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (!dir.empty() && runnable(fs::path(dir) / name)) return fs::path(dir) / name;
  }
  throw Error("blender backend: '" + name +
              "' is not on PATH (apt install blender, or set render.blender.executable)");
}

std::string quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    if (c == '\'') {
      q += "'\\''";
    } else {
      q += c;
    }
  }
  return q + "'";
}

// A private scratch folder, removed with everything in it.
struct ScratchDir {
  fs::path path;
  ScratchDir() {
    static int counter = 0;
    path = fs::temp_directory_path() /
           ("fxr-blender-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// Blender's own words: the script's fxr_error line, else the last lines it
// printed (a Python traceback's last line, "Segmentation fault", ...).
std::string blender_message(const fs::path& log) {
  std::ifstream in(log);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) {
    if (line.starts_with("fxr_error: ")) return line.substr(11);
    if (!line.empty() && !line.starts_with("fxr_frame")) lines.push_back(line);
  }
  std::string tail;
  for (size_t i = lines.size() > 2 ? lines.size() - 2 : 0; i < lines.size(); ++i) {
    if (!tail.empty()) tail += " | ";
    tail += lines[i];
  }
  return tail.empty() ? "no output" : tail;
}

}  // namespace

const char* blender_script() { return kBlenderScript; }

BlenderRenderer::BlenderRenderer(FaceRenderer& geometry, fs::path glb)
    : geometry_(geometry), glb_(std::move(glb)), executable_(find_executable(geometry.config().blender.executable)) {
  require_file(glb_, "character file");
}

BlenderRenderer::~BlenderRenderer() = default;

std::vector<Frame> BlenderRenderer::render(const std::vector<RenderRequest>& requests) {
  coverage_.clear();
  if (requests.empty()) return {};
  const RenderConfig& cfg = geometry_.config();
  const Character& c = geometry_.character();
  const size_t n = c.vertex_count();
  ScratchDir dir;
  std::ofstream bin(dir.path / "data.f32", std::ios::binary);
  size_t offset = 0;  // in floats
  auto put = [&](const float* p, size_t count) {
    bin.write(reinterpret_cast<const char*>(p), static_cast<std::streamsize>(count * sizeof(float)));
    const size_t at = offset;
    offset += count;
    return at;
  };
  nlohmann::json batch = {{"glb", fs::absolute(glb_).string()},
                          {"data", (dir.path / "data.f32").string()},
                          {"vertices", n},
                          {"width", cfg.width},
                          {"height", cfg.height},
                          {"fov_y_deg", cfg.fov_y_deg},
                          {"samples", cfg.blender.samples},
                          {"threads", cfg.threads}};
  batch["neutral"] = put(c.neutral[0].data(), 3 * n);
  std::vector<float> hidden;
  for (uint8_t h : geometry_.hidden_vertices()) hidden.push_back(h ? 1.0f : 0.0f);
  batch["hidden"] = put(hidden.data(), n);
  batch["cover"] = put(geometry_.cover().data(), n);

  std::vector<SceneState> states;
  nlohmann::json frames = nlohmann::json::array();
  for (size_t i = 0; i < requests.size(); ++i) {
    const RenderRequest& r = requests[i];
    states.push_back(geometry_.prepare(r.weights, r.pose, r.seed));
    const SceneState& s = states.back();
    const Eigen::Isometry3d& wc = s.camera.world_from_camera();
    nlohmann::json lights = nlohmann::json::array();
    for (const Light& l : s.lighting.lights) {
      lights.push_back({{"direction", {l.direction.x(), l.direction.y(), l.direction.z()}},
                        {"intensity", l.intensity},
                        {"shadows", l.shadows},
                        {"angle", l.angle}});
    }
    std::vector<double> rot;
    for (int row = 0; row < 3; ++row)
      for (int col = 0; col < 3; ++col) rot.push_back(wc.linear()(row, col));
    frames.push_back({{"positions", put(geometry_.positions()[0].data(), 3 * n)},
                      {"albedo", put(geometry_.albedo()[0].data(), 3 * n)},
                      {"camera",
                       {{"origin", {wc.translation().x(), wc.translation().y(), wc.translation().z()}},
                        {"rotation", rot}}},
                      {"lights", lights},
                      {"ambient", s.lighting.ambient},
                      {"out", (dir.path / ("frame" + std::to_string(i) + ".png")).string()}});
  }
  bin.close();
  if (!bin) throw Error("blender backend: cannot write " + (dir.path / "data.f32").string());
  batch["frames"] = std::move(frames);
  write_file_atomic(dir.path / "batch.json", batch.dump());
  write_file_atomic(dir.path / "render.py", blender_script());

  const fs::path log = dir.path / "blender.log";
  const std::string cmd = quoted(executable_.string()) + " -b --factory-startup --python-exit-code 1 -P " +
                          quoted((dir.path / "render.py").string()) + " -- " +
                          quoted((dir.path / "batch.json").string()) + " > " + quoted(log.string()) + " 2>&1";
  const int status = std::system(cmd.c_str());
  if (status != 0) {
    // The shell reports a child killed by signal N as exit code 128 + N.
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    const std::string why = WIFSIGNALED(status) ? "killed by signal " + std::to_string(WTERMSIG(status))
                            : code > 128        ? "killed by signal " + std::to_string(code - 128)
                                                : "exit code " + std::to_string(code);
    throw Error("blender backend: Blender failed (" + why + "): " + blender_message(log));
  }

  std::vector<Frame> out;
  for (size_t i = 0; i < requests.size(); ++i) {
    const fs::path png = dir.path / ("frame" + std::to_string(i) + ".png");
    if (!fs::exists(png)) throw Error("blender backend: Blender wrote no image for frame " + std::to_string(i) + ": " +
                                      blender_message(log));
    std::vector<uint8_t> alpha;
    Image rgba = read_image(png, &alpha);
    if (rgba.width != cfg.width || rgba.height != cfg.height) throw Error("blender backend: image of the wrong size");
    // The head over the background, in linear light as fxr's ray tracer would.
    const Backdrop backdrop = states[i].lighting.backdrop();
    const Vec3 gain = states[i].look.gain;
    for (size_t p = 0; p < alpha.size(); ++p) {
      const float a = static_cast<float>(alpha[p]) / 255.0f;
      const int x = static_cast<int>(p % size_t(cfg.width)), y = static_cast<int>(p / size_t(cfg.width));
      const Vec3 bg = backdrop.at((static_cast<float>(x) + 0.5f) / static_cast<float>(cfg.width),
                                  (static_cast<float>(y) + 0.5f) / static_cast<float>(cfg.height));
      for (size_t ch = 0; ch < 3; ++ch) {
        const int k = static_cast<int>(ch);
        const float lin = a * decode_srgb(rgba.rgb[3 * p + ch]) + (1 - a) * bg[k];
        rgba.rgb[3 * p + ch] = encode_srgb(gain[k] * lin);
      }
    }
    apply_camera_look(rgba, states[i].look, states[i].seed);
    out.push_back({std::move(rgba), std::move(states[i].landmarks)});
    coverage_.push_back(std::move(alpha));
  }
  return out;
}

}  // namespace fxr::render
