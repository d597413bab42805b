#pragma once
// Frames from a video file (OpenCV's ffmpeg backend), one image, or a folder of
// images (sorted by name). OpenCV stays inside video.cpp.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "core/image.hpp"

namespace fxr {

class FrameSource {
 public:
  // Throws fxr::Error naming the path when it cannot be opened.
  explicit FrameSource(const std::filesystem::path& input);
  ~FrameSource();
  // The next frame, or nullopt at the end.
  std::optional<Image> next();
  double fps() const;            // 0 for image folders
  long frame_count() const;      // best guess, -1 unknown
  const std::string& name_of_last() const;  // file name (folders) or frame number

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fxr
