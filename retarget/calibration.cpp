#include "retarget/calibration.hpp"

#include <algorithm>

#include "core/error.hpp"
#include "face/detector.hpp"
#include "render/face_renderer.hpp"
#include "retarget/evaluate.hpp"

namespace fxr::retarget {

face::Points68 character_neutral(const Character& c, const face::AlignmentTemplate& t,
                                 const face::LandmarkPredictor& predictor) {
  render::RenderConfig cfg;
  cfg.width = cfg.height = 256;
  render::FaceRenderer r(c, cfg);
  const render::Frame f = r.render({}, {});
  const face::FaceDetector detector;
  const auto box = detector.detect(f.image);
  if (!box) throw Error("calibration: the detector finds no face on the character's neutral render");
  return face::align(predictor.predict(f.image, *box), t);
}

std::optional<face::Points68> actor_neutral(const Track& t, const face::AlignmentTemplate& tmpl, size_t min_frames) {
  const std::vector<uint8_t> rest = rest_mask(t);
  std::vector<face::Points68> frames;
  for (size_t i = 0; i < t.frames.size(); ++i) {
    if (rest[i]) frames.push_back(face::align(t.frames[i].landmarks, tmpl));
  }
  if (frames.size() < min_frames) return std::nullopt;
  face::Points68 out{};
  std::vector<float> v(frames.size());
  for (size_t j = 0; j < kNumLandmarks; ++j) {
    for (int axis = 0; axis < 2; ++axis) {
      for (size_t k = 0; k < frames.size(); ++k) v[k] = frames[k][j][axis];
      const auto mid = v.begin() + static_cast<long>(v.size() / 2);
      std::nth_element(v.begin(), mid, v.end());
      out[j][axis] = *mid;
    }
  }
  return out;
}

}  // namespace fxr::retarget
