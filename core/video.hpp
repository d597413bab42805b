#pragma once
// Frames from a video file (OpenCV's ffmpeg backend), one image, a folder of
// images (sorted by name), a camera or a network stream. OpenCV stays inside
// video.cpp.
#include <atomic>
#include <chrono>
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

// A live input: "camera:N" (V4L2 device N) or a stream OpenCV's FFmpeg
// backend opens (udp://, rtp://, rtsp://, http:// MJPEG, ...: any "scheme://").
bool is_live_input(const std::string& input);

class FrameSource {
 public:
  // Throws fxr::Error naming the input when it cannot be opened. A live
  // input ends when `stop` (if given) is set, the camera fails, or a stream
  // sends nothing for 3 s.
  explicit FrameSource(const std::filesystem::path& input, const std::atomic<bool>* stop = nullptr);
  ~FrameSource();
  // The next frame, or nullopt at the end. Live: the newest frame that
  // arrived since the last call, waiting for one; those it replaced while
  // the caller was busy are dropped, not queued (the reader runs on its own
  // thread, so a slow frame never delays the ones after it).
  std::optional<Image> next();
  long frame_count() const;      // best guess, -1 unknown (and live)
  double fps() const;            // the video's frame rate; 0 for images and live inputs (their frames are dropped)
  bool live() const;
  // When the last frame next() returned was read off its source.
  std::chrono::steady_clock::time_point arrival() const;
  size_t dropped() const;        // live frames dropped so far
  size_t index() const;          // the last frame's number in the source (live: counting those dropped)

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
