// Render throughput: renders/s including deformation, eye rotation, normals,
// BVH refit, tracing, shading and sRGB encoding, and the primary + shadow ray
// rate. Each sample draws a new expression (2-5 active targets) and pose, as
// datagen will. With `blender`, the same frames through the headless-Blender
// backend in one batch (one Blender process), its start-up timed apart.
// Usage: fxr_bench CHARACTER.glb SIZE THREADS [FRAMES] [blender]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/gltf_io.hpp"
#include "core/random.hpp"
#include "render/blender_backend.hpp"
#include "render/face_renderer.hpp"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s CHARACTER.glb SIZE THREADS [FRAMES]\n", argv[0]);
    return 2;
  }
  try {
    const fxr::Character c = fxr::load_character(argv[1]);
    // FXR_RENDER_CONFIG: a render config to measure instead of the built-in
    // defaults (scripts/bench.sh realism compares two).
    fxr::render::RenderConfig cfg;
    if (const char* file = std::getenv("FXR_RENDER_CONFIG")) cfg = fxr::render::load_render_config(file);
    cfg.width = cfg.height = std::atoi(argv[2]);
    cfg.threads = static_cast<unsigned>(std::atoi(argv[3]));
    const int frames = argc > 4 ? std::atoi(argv[4]) : 300;
    fxr::render::FaceRenderer r(c, cfg);
    fxr::Rng rng(1);
    auto sample = [&](fxr::Weights& w, fxr::render::Pose& p) {
      w.clear();
      const int active = 2 + static_cast<int>(rng.uniform() * 4);
      for (int i = 0; i < active; ++i) {
        w.emplace_back(static_cast<size_t>(rng.uniform() * static_cast<double>(c.targets.size())),
                       static_cast<float>(rng.uniform(0.1, 1.0)));
      }
      p = {rng.uniform(-40, 40), rng.uniform(-20, 20), rng.uniform(-15, 15)};
    };
    fxr::Weights w;
    fxr::render::Pose p;
    if (argc > 5 && std::string(argv[5]) == "blender") {
      fxr::render::BlenderRenderer b(r, argv[1]);
      auto timed = [&](int n) {
        std::vector<fxr::render::RenderRequest> batch;
        for (int i = 0; i < n; ++i) {
          sample(w, p);
          batch.push_back({w, p, 0});
        }
        const auto a = std::chrono::steady_clock::now();
        b.render(batch);
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
      };
      const double one = timed(1), all = timed(frames);
      const double per_frame = (all - one) / (frames - 1);
      std::printf("blender size %4d  threads %u  renders/s %7.2f (batch of %d incl. Blender start-up %.1f s; "
                  "%.0f ms a frame after it, %.2f renders/s)  Cycles %d samples\n",
                  cfg.width, cfg.threads, frames / all, frames, one - per_frame, 1e3 * per_frame, 1.0 / per_frame,
                  cfg.blender.samples);
      return 0;
    }
    for (int i = 0; i < 10; ++i) {  // warm-up: first BVH build, caches
      sample(w, p);
      r.render(w, p);
    }
    // Rays: one primary per pixel plus a shadow ray per shadowed light for each
    // pixel the head covers (counted on the first frame).
    std::vector<double> times;
    size_t covered = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < frames; ++i) {
      sample(w, p);
      const auto a = std::chrono::steady_clock::now();
      const fxr::render::Frame f = r.render(w, p, static_cast<uint64_t>(i));
      times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count());
      if (i == 0) {
        const uint8_t* bg = f.image.at(0, 0);
        for (size_t k = 0; k < f.image.rgb.size(); k += 3) {
          covered += !(f.image.rgb[k] == bg[0] && f.image.rgb[k + 1] == bg[1] && f.image.rgb[k + 2] == bg[2]);
        }
      }
    }
    const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::sort(times.begin(), times.end());
    const double median = times[times.size() / 2];
    const double pixels = double(cfg.width) * cfg.height;
    double shadowed_lights = 0;
    for (const auto& l : cfg.lights) shadowed_lights += l.shadows ? 1 : 0;
    // An upper bound on shadow rays: every covered pixel, every shadowed light.
    const double rays = pixels + double(covered) * shadowed_lights;
    std::printf("size %4d  threads %u  renders/s %7.1f (median %.2f ms, mean %.2f ms)  Mrays/s %6.1f\n",
                cfg.width, cfg.threads, 1.0 / median, 1e3 * median, 1e3 * total / frames,
                rays / median / 1e6);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fxr_bench: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
