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

namespace {
double median(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<long>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}
}  // namespace

void ActorCalibration::apply_to(RetargetOptions& o) const {
  o.landmark_offset = offset;
  o.straight_ahead = straight_ahead;
  o.gaze_zero = gaze_zero;
}

std::optional<ActorCalibration> calibrate_actor(const Track& first, const Character& c,
                                                const face::AlignmentTemplate& tmpl,
                                                const face::LandmarkPredictor& predictor, bool pose,
                                                size_t min_frames) {
  const auto actor = actor_neutral(first, tmpl, min_frames);
  if (!actor) return std::nullopt;
  ActorCalibration cal;
  const std::vector<uint8_t> rest = rest_mask(first);
  cal.rest_frames = static_cast<size_t>(std::count(rest.begin(), rest.end(), 1));
  const face::Points68 neutral = character_neutral(c, tmpl, predictor);
  for (size_t j = 0; j < kNumLandmarks; ++j) {
    cal.offset[j] = neutral[j] - (*actor)[j];
    cal.mean_shift += static_cast<double>(cal.offset[j].norm()) / kNumLandmarks;
  }
  if (!pose) return cal;
  std::vector<double> yaw, pitch, roll;
  std::array<std::vector<double>, 2> h, v;
  for (size_t i = 0; i < first.frames.size(); ++i) {
    const FrameResult& f = first.frames[i];
    if (!rest[i]) continue;
    if (f.posed) {
      yaw.push_back(f.camera_pose.yaw_deg);
      pitch.push_back(f.camera_pose.pitch_deg);
      roll.push_back(f.camera_pose.roll_deg);
    }
    for (size_t s = 0; s < 2; ++s) {
      if (!f.iris[s]) continue;
      h[s].push_back(f.gaze[s].horizontal);
      v[s].push_back(f.gaze[s].vertical);
    }
  }
  if (!yaw.empty()) cal.straight_ahead = render::Pose{median(yaw), median(pitch), median(roll)};
  if (!h[0].empty() && !h[1].empty()) {
    cal.gaze_zero = std::array<GazeOffset, 2>{GazeOffset{median(h[0]), median(v[0])},
                                              GazeOffset{median(h[1]), median(v[1])}};
  }
  return cal;
}

std::optional<face::Points68> actor_neutral(const Track& t, const face::AlignmentTemplate& tmpl, size_t min_frames) {
  const std::vector<uint8_t> rest = rest_mask(t);
  std::vector<face::Points68> frames;
  for (size_t i = 0; i < t.frames.size(); ++i) {
    if (rest[i]) frames.push_back(face::align(t.frames[i].landmarks, tmpl));
  }
  if (frames.empty() || frames.size() < min_frames) return std::nullopt;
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
