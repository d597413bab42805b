// Render throughput: renders/s including deformation, eye rotation, normals,
// BVH refit, tracing, shading and sRGB encoding, and the primary + shadow ray
// rate. Each sample draws a new expression (2-5 active targets) and pose, as
// datagen will. With `blender`, the same frames through the headless-Blender
// backend in one batch (one Blender process), its start-up timed apart. With
// `datagen DATAGEN.yaml`, renders as datagen makes them: that config's render
// settings (randomised light, skin, backdrop and camera look, hard shadows),
// THREADS renderers of one thread each working through the frames together,
// samples/s over all of them (the per-frame figure without it is one frame
// at a time on THREADS threads, the render config's soft-shadowed look).
// Usage: fxr_bench CHARACTER.glb SIZE THREADS [FRAMES] [blender | datagen DATAGEN.yaml]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/gltf_io.hpp"
#include "core/image.hpp"
#include "core/parallel.hpp"
#include "core/random.hpp"
#include "datagen/config.hpp"
#include "render/blender_backend.hpp"
#include "render/face_renderer.hpp"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s CHARACTER.glb SIZE THREADS [FRAMES] [blender | datagen DATAGEN.yaml]\n", argv[0]);
    return 2;
  }
  // A mode that is not one of the two, or datagen without its config, is an
  // error, not the plain measurement under another name.
  const std::string mode = argc > 5 ? argv[5] : "";
  if (!mode.empty() && mode != "blender" && mode != "datagen") {
    std::fprintf(stderr, "fxr_bench: error: unknown mode '%s' (blender or datagen)\n", mode.c_str());
    return 2;
  }
  if (mode == "datagen" && argc < 7) {
    std::fprintf(stderr, "fxr_bench: error: datagen needs its config: ... datagen DATAGEN.yaml\n");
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
    if (mode == "datagen") {
      fxr::render::RenderConfig dc = fxr::datagen::load_datagen_config(argv[6]).render;
      dc.width = dc.height = cfg.width;
      dc.threads = 1;
      const unsigned workers = cfg.threads;
      std::vector<std::pair<fxr::Weights, fxr::render::Pose>> draws(static_cast<size_t>(frames));
      for (auto& [dw, dp] : draws) sample(dw, dp);
      fxr::WorkerPool pool(workers);
      const fxr::OpenCvOneThread one_opencv_thread;  // as datagen runs them
      std::vector<std::unique_ptr<fxr::render::FaceRenderer>> renderers(pool.threads());
      // Warm-up: each renderer's first picture traces the neutral's occlusion,
      // and each target's the first time a frame uses it (once a renderer).
      pool.parallel_for(pool.threads(), [&](size_t, unsigned k) {
        renderers[k] = std::make_unique<fxr::render::FaceRenderer>(c, dc);
        for (size_t t = 0; t < c.targets.size(); ++t) renderers[k]->render({{t, 1.0f}}, {});
      });
      const auto t0 = std::chrono::steady_clock::now();
      pool.parallel_for(draws.size(), [&](size_t i, unsigned k) {
        renderers[k]->render(draws[i].first, draws[i].second, static_cast<uint64_t>(i));
      });
      const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::printf("datagen renders size %4d  %u renderers of 1 thread  samples/s %7.1f (%d frames in %.2f s; %s's "
                  "render settings)\n",
                  cfg.width, pool.threads(), frames / total, frames, total, argv[6]);
      return 0;
    }
    if (mode == "blender") {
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
