// seed_character DIR: a tiny but valid character (a few vertices, two targets,
// two parts) as DIR/tiny.glb, the character fuzz target's seed; the full ICT
// file is 40 MB, too slow to mutate.
#include <cstdio>

#include "core/gltf_io.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: seed_character DIR\n");
    return 2;
  }
  fxr::Character c;
  for (int i = 0; i < 72; ++i) c.neutral.push_back({0.01f * float(i % 9), 0.01f * float(i / 9), 0.0f});
  for (uint32_t i = 0; i + 10 < 72; ++i) c.triangles.push_back({i, i + 1, i + 9});
  c.parts = {{"face", 0, 64}, {"iris_left", 64, 8}};
  c.targets = {{"jawOpen", {1, 2, 3}, {{0, -0.01f, 0}, {0, -0.02f, 0}, {0, -0.01f, 0}}},
               {"eyeBlinkLeft", {65}, {{0, 0.001f, 0}}}};
  for (uint32_t i = 0; i < fxr::kNumLandmarks; ++i) c.landmarks[i] = i;
  for (uint32_t i = 0; i < 8; ++i) c.jaw_right_substitutes[i] = c.jaw_left_substitutes[i] = i;
  c.eyes = {fxr::Eyeball{{0.02f, 0.04f, -0.01f}, 0.012f}, fxr::Eyeball{{-0.02f, 0.04f, -0.01f}, 0.012f}};
  c.validate();
  fxr::save_character(c, std::filesystem::path(argv[1]) / "tiny.glb");
  return 0;
}
