#include "retarget/preview.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "render/face_renderer.hpp"

namespace fxr::retarget {

struct Preview::Impl {
  struct Avatar {
    std::unique_ptr<render::FaceRenderer> renderer;
    DriveMap drive;  // the model's weights -> this character's, by name
  };
  std::vector<Avatar> avatars;
  int height;
};

Preview::Preview(const std::vector<const Character*>& characters, const std::vector<std::string>& names, int height,
                 unsigned threads)
    : impl_(std::make_unique<Impl>()) {
  impl_->height = height;
  render::RenderConfig cfg;
  cfg.width = cfg.height = height;
  cfg.threads = threads;
  for (const Character* c : characters) {
    Impl::Avatar a;
    a.drive = drive_map(*c, names);
    a.renderer = std::make_unique<render::FaceRenderer>(*c, cfg);
    impl_->avatars.push_back(std::move(a));
  }
}

Preview::~Preview() = default;

Image Preview::compose(const Image& frame, const FrameResult& r) {
  const int h = impl_->height;
  const int fw = std::max(2, 2 * static_cast<int>(std::lround(0.5 * frame.width * h / std::max(1, frame.height))));
  const float s = static_cast<float>(h) / static_cast<float>(frame.height);
  Image left = resized(frame, fw, h);
  if (r.found) {
    std::vector<Eigen::Vector2f> pts;
    for (const auto& p : r.landmarks) pts.push_back(s * p);
    draw_points(left, pts, {40, 230, 60}, 1);
    std::vector<Eigen::Vector2f> irises;
    for (const auto& c : r.iris) {
      if (c) irises.push_back(s * *c);
    }
    draw_points(left, irises, {255, 60, 40}, 2);
  } else {
    for (int x = 0; x < fw; ++x) {
      for (int y : {0, 1, h - 2, h - 1}) std::copy_n(std::array<uint8_t, 3>{220, 30, 30}.data(), 3, left.at(x, y));
    }
    for (int y = 0; y < h; ++y) {
      for (int x : {0, 1, fw - 2, fw - 1}) std::copy_n(std::array<uint8_t, 3>{220, 30, 30}.data(), 3, left.at(x, y));
    }
  }
  Image out(fw + h * static_cast<int>(impl_->avatars.size()), h);
  for (int y = 0; y < h; ++y) std::copy_n(left.at(0, y), size_t(fw) * 3, out.at(0, y));
  int x0 = fw;
  for (auto& a : impl_->avatars) {
    Weights w;
    render::Pose pose;
    if (r.found) {
      w = drive(a.drive, r.weights.data());
      pose = r.pose;
    }
    const render::Frame f = a.renderer->render(w, pose);
    for (int y = 0; y < h; ++y) std::copy_n(f.image.at(0, y), size_t(h) * 3, out.at(x0, y));
    x0 += h;
  }
  return out;
}

}  // namespace fxr::retarget
