#pragma once
// Frames from a video file (OpenCV's ffmpeg backend), one image, or a folder of
// images (sorted by name). OpenCV stays inside video.cpp.
#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include "core/image.hpp"

namespace fxr {

// The images a path names: a folder's .png/.jpg/.jpeg/.bmp files sorted by
// name, or the image itself; empty for anything else (a video). Throws
// fxr::Error when the path does not exist or a folder holds no image.
std::vector<std::filesystem::path> image_files(const std::filesystem::path& input);

class FrameSource {
 public:
  // Throws fxr::Error naming the path when it cannot be opened.
  explicit FrameSource(const std::filesystem::path& input);
  ~FrameSource();
  // The next frame, or nullopt at the end.
  std::optional<Image> next();
  long frame_count() const;      // best guess, -1 unknown
  double fps() const;            // the video's frame rate; 0 for images

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// An MP4 (MPEG-4 part 2, OpenCV's ffmpeg backend) written to a temporary
// sibling and renamed into place by close(); destroyed without close(), it
// leaves nothing behind.
class VideoWriter {
 public:
  // Throws fxr::Error when `out` is not an .mp4 or its folder is missing.
  VideoWriter(const std::filesystem::path& out, double fps);
  ~VideoWriter();
  // Every frame must have the size of the first.
  void write(const Image& frame);
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fxr
