#pragma once
// The contact sheet: every blendshape at weight 1, then the neutral face at a
// few head poses, one tile each, captioned.
#include "core/image.hpp"
#include "render/face_renderer.hpp"

namespace fxr::render {

struct SheetOptions {
  int columns = 10;
  bool draw_landmarks = false;
  uint64_t seed = 0;
};

// The renderer's configured size is the tile size. Tile i is rendered with
// seed options.seed + i. Requires: options.columns >= 1. Leaves the renderer
// posed for the last tile.
Image render_sheet(FaceRenderer& renderer, const SheetOptions& options);

}  // namespace fxr::render
