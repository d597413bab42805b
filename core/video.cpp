#include "core/video.hpp"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <thread>
#include <vector>

#include "core/atomic_file.hpp"
#include "core/error.hpp"

namespace fxr {
namespace {

bool is_image(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp";
}

Image to_rgb(const cv::Mat& bgr) {
  Image img(bgr.cols, bgr.rows);
  cv::Mat rgb(img.height, img.width, CV_8UC3, img.rgb.data());
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return img;
}

}  // namespace

bool is_live_input(const std::string& input) {
  return input.starts_with("camera:") || input.find("://") != std::string::npos;
}

struct FrameSource::Impl {
  cv::VideoCapture video;
  std::vector<std::filesystem::path> files;
  size_t next_file = 0;
  std::chrono::steady_clock::time_point arrival;
  size_t index = 0, returned = 0;
  // Live: the reader thread keeps one slot, the newest frame.
  bool live = false;
  const std::atomic<bool>* stop = nullptr;
  std::thread reader;
  std::mutex m;
  std::condition_variable wake;
  cv::Mat slot;
  std::chrono::steady_clock::time_point slot_arrival;
  bool full = false, ended = false, quit = false;
  size_t dropped = 0, read = 0, slot_index = 0;

  void read_live() {
    cv::Mat bgr;
    while (video.read(bgr) && !bgr.empty()) {
      const auto t = std::chrono::steady_clock::now();
      std::lock_guard<std::mutex> lock(m);
      if (quit) break;
      if (full) ++dropped;
      cv::swap(slot, bgr);
      slot_arrival = t;
      slot_index = read++;
      full = true;
      wake.notify_one();
    }
    std::lock_guard<std::mutex> lock(m);
    ended = true;
    wake.notify_one();
  }

  bool stopped() const { return stop && stop->load(); }

  std::optional<Image> next_live() {
    cv::Mat bgr;
    {
      std::unique_lock<std::mutex> lock(m);
      // Wakes every 50 ms to see `stop` (a signal handler cannot notify).
      while (!full && !ended && !stopped()) wake.wait_for(lock, std::chrono::milliseconds(50));
      if (!full || stopped()) return std::nullopt;
      cv::swap(bgr, slot);
      arrival = slot_arrival;
      index = slot_index;
      full = false;
    }
    return to_rgb(bgr);
  }
};

std::vector<std::filesystem::path> image_files(const std::filesystem::path& input) {
  namespace fs = std::filesystem;
  if (!fs::exists(input)) throw Error(input.string() + ": no such file or directory");
  std::vector<fs::path> files;
  if (fs::is_directory(input)) {
    for (const auto& e : fs::directory_iterator(input)) {
      if (e.is_regular_file() && is_image(e.path())) files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    if (files.empty()) throw Error(input.string() + ": no images (.png, .jpg) in this folder");
  } else if (is_image(input)) {
    files.push_back(input);
  }
  return files;
}

FrameSource::FrameSource(const std::filesystem::path& input, const std::atomic<bool>* stop)
    : impl_(std::make_unique<Impl>()) {
  const std::string s = input.string();
  if (is_live_input(s)) {
    impl_->live = true;
    impl_->stop = stop;
    if (s.starts_with("camera:")) {
      const std::string n = s.substr(7);
      if (n.empty() || n.size() > 3 || !std::all_of(n.begin(), n.end(), [](unsigned char c) { return std::isdigit(c); })) {
        throw Error(s + ": a camera is camera:N, N the V4L2 device number (/dev/videoN)");
      }
      // OpenCV warns on stderr as well when there is no such camera: the error says it once.
      const auto level = cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
      const bool opened = impl_->video.open(std::stoi(n), cv::CAP_V4L2);
      cv::utils::logging::setLogLevel(level);
      if (!opened) throw Error(s + ": cannot open /dev/video" + n);
    } else {
      // A stream that stops sending ends after 3 s (UDP has no end of stream).
      const std::vector<int> params{cv::CAP_PROP_OPEN_TIMEOUT_MSEC, 10000, cv::CAP_PROP_READ_TIMEOUT_MSEC, 3000};
      if (!impl_->video.open(s, cv::CAP_FFMPEG, params)) throw Error(s + ": cannot open the stream (nothing sent within 10 s?)");
    }
    impl_->reader = std::thread([this] { impl_->read_live(); });
    return;
  }
  impl_->files = image_files(input);
  if (impl_->files.empty() && !impl_->video.open(s, cv::CAP_FFMPEG)) {
    throw Error(s + ": not a readable video or image");
  }
}

FrameSource::~FrameSource() {
  if (!impl_->reader.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(impl_->m);
    impl_->quit = true;
  }
  impl_->reader.join();  // at most one frame, or the stream's read timeout
}

std::optional<Image> FrameSource::next() {
  if (impl_->live) return impl_->next_live();
  impl_->arrival = std::chrono::steady_clock::now();
  impl_->index = impl_->returned++;
  if (!impl_->files.empty()) {
    if (impl_->next_file >= impl_->files.size()) return std::nullopt;
    return read_image(impl_->files[impl_->next_file++]);
  }
  cv::Mat bgr;
  if (!impl_->video.read(bgr) || bgr.empty()) return std::nullopt;
  return to_rgb(bgr);
}

size_t FrameSource::index() const { return impl_->index; }

bool FrameSource::live() const { return impl_->live; }
std::chrono::steady_clock::time_point FrameSource::arrival() const { return impl_->arrival; }
size_t FrameSource::dropped() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->dropped;
}

long FrameSource::frame_count() const {
  if (impl_->live) return -1;
  if (!impl_->files.empty()) return static_cast<long>(impl_->files.size());
  const double n = impl_->video.get(cv::CAP_PROP_FRAME_COUNT);
  return n > 0 ? static_cast<long>(n) : -1;
}

double FrameSource::fps() const {
  // Live: the capture belongs to the reader thread.
  if (impl_->live || !impl_->files.empty()) return 0;
  const double f = impl_->video.get(cv::CAP_PROP_FPS);
  return f > 0 && std::isfinite(f) ? f : 0;
}

struct VideoWriter::Impl {
  std::filesystem::path out, tmp;
  double fps;
  cv::VideoWriter writer;
  int width = 0, height = 0;
  size_t frames = 0;
  cv::Mat bgr;
};

VideoWriter::VideoWriter(const std::filesystem::path& out, double fps) : impl_(std::make_unique<Impl>()) {
  if (out.extension() != ".mp4") throw Error(out.string() + ": the preview must be an .mp4 file");
  if (!(fps > 0)) throw Error(out.string() + ": frame rate must be > 0");
  impl_->out = out;
  // OpenCV picks the container by extension: keep .mp4 on the temporary name.
  impl_->tmp = temp_path_for(out);
  impl_->tmp += ".mp4";
  impl_->fps = fps;
}

VideoWriter::~VideoWriter() {
  if (!impl_) return;
  impl_->writer.release();
  std::error_code ec;
  std::filesystem::remove(impl_->tmp, ec);
}

void VideoWriter::write(const Image& frame) {
  if (!impl_->writer.isOpened()) {
    impl_->width = frame.width;
    impl_->height = frame.height;
    if (!impl_->writer.open(impl_->tmp.string(), cv::CAP_FFMPEG, cv::VideoWriter::fourcc('m', 'p', '4', 'v'),
                            impl_->fps, cv::Size(frame.width, frame.height))) {
      throw Error(impl_->out.string() + ": cannot write video (OpenCV/ffmpeg has no MPEG-4 encoder?)");
    }
  }
  if (frame.width != impl_->width || frame.height != impl_->height) {
    throw Error(impl_->out.string() + ": frames of different sizes");
  }
  const cv::Mat rgb(frame.height, frame.width, CV_8UC3, const_cast<uint8_t*>(frame.rgb.data()));
  cv::cvtColor(rgb, impl_->bgr, cv::COLOR_RGB2BGR);
  impl_->writer.write(impl_->bgr);
  ++impl_->frames;
}

void VideoWriter::close() {
  if (!impl_->writer.isOpened()) throw Error(impl_->out.string() + ": no frames to write");
  impl_->writer.release();
  // OpenCV's writer reports no write errors: a full disk shows as a file
  // that does not read back with every frame.
  cv::VideoCapture check(impl_->tmp.string(), cv::CAP_FFMPEG);
  const double frames = check.isOpened() ? check.get(cv::CAP_PROP_FRAME_COUNT) : 0;
  check.release();
  if (frames != static_cast<double>(impl_->frames)) {
    std::error_code ec;
    const auto space = std::filesystem::space(impl_->tmp.parent_path(), ec);
    std::filesystem::remove(impl_->tmp, ec);
    throw Error("cannot write " + impl_->out.string() + ": " +
                (space.available < (1u << 20) ? "No space left on device" : "the video written does not read back"));
  }
  commit_temp(impl_->tmp, impl_->out);
}

}  // namespace fxr
