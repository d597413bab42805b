#pragma once
// The headless-Blender render backend: the same frames as FaceRenderer (same
// posed mesh, camera, lights and colours) drawn by Blender's Cycles on the
// CPU, many frames per Blender process. fxr poses the mesh (expressions,
// identity, gaze) and Blender only draws it, so the exactly projected
// landmarks of the Embree renderer hold for the Blender image too.
#include <filesystem>
#include <vector>

#include "render/face_renderer.hpp"

namespace fxr::render {

struct RenderRequest {
  Weights weights;
  Pose pose;
  uint64_t seed = 0;  // lights, skin tone, background when randomised
};

class BlenderRenderer {
 public:
  // `geometry` poses the mesh and projects landmarks (its face, via
  // set_face, is the one rendered); `glb` is the character file Blender
  // imports. Throws fxr::Error when Blender cannot be found.
  BlenderRenderer(FaceRenderer& geometry, std::filesystem::path glb);
  ~BlenderRenderer();
  // One Blender process renders every request; throws fxr::Error with
  // Blender's own message when it fails.
  std::vector<Frame> render(const std::vector<RenderRequest>& requests);
  // The coverage (alpha, 0-255) of the head in each image of the last render().
  const std::vector<std::vector<uint8_t>>& coverage() const { return coverage_; }

 private:
  FaceRenderer& geometry_;
  std::filesystem::path glb_, executable_;
  std::vector<std::vector<uint8_t>> coverage_;
};

// The Python script fxr runs inside Blender (render/blender_render.py).
const char* blender_script();

}  // namespace fxr::render
