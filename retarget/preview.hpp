#pragma once
// The preview: the input frame with its landmarks (and irises) drawn, beside
// each character rendered by the Embree renderer at the frame's predicted
// weights and head pose (the paper's multi-character figure).
#include <memory>
#include <string>
#include <vector>

#include "core/character.hpp"
#include "core/image.hpp"
#include "retarget/pipeline.hpp"

namespace fxr::retarget {

class Preview {
 public:
  // `names`: the model's blendshapes; every character must have them all.
  // Tiles are `height` pixels square (even, for the video encoder).
  // Requires: the characters outlive the preview; height even and >= 2 (not
  // checked). Throws fxr::Error naming the first blendshape a character lacks.
  Preview(const std::vector<const Character*>& characters, const std::vector<std::string>& names, int height,
          unsigned threads);
  ~Preview();
  // One side-by-side picture. A frame without a face shows the characters at
  // rest and a red border round the input. Requires: a non-empty frame; a found
  // r has one weight per name. Ensures: height high, the input scaled to it
  // (width rounded to even) then one tile per character. Not thread-safe.
  Image compose(const Image& frame, const FrameResult& r);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fxr::retarget
