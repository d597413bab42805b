#pragma once
// Frames from a video file (OpenCV's ffmpeg backend), one image, or a folder of
// images (sorted by name). OpenCV stays inside video.cpp.
#include <filesystem>
#include <memory>
#include <optional>

#include "core/image.hpp"

namespace fxr {

class FrameSource {
 public:
  // Throws fxr::Error naming the path when it cannot be opened.
  explicit FrameSource(const std::filesystem::path& input);
  ~FrameSource();
  // The next frame, or nullopt at the end.
  std::optional<Image> next();
  long frame_count() const;      // best guess, -1 unknown

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fxr
