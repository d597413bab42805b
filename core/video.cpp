#include "core/video.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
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

}  // namespace

struct FrameSource::Impl {
  cv::VideoCapture video;
  std::vector<std::filesystem::path> files;
  size_t next_file = 0;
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

FrameSource::FrameSource(const std::filesystem::path& input) : impl_(std::make_unique<Impl>()) {
  impl_->files = image_files(input);
  if (impl_->files.empty() && !impl_->video.open(input.string(), cv::CAP_FFMPEG)) {
    throw Error(input.string() + ": not a readable video or image");
  }
}

FrameSource::~FrameSource() = default;

std::optional<Image> FrameSource::next() {
  if (!impl_->files.empty()) {
    if (impl_->next_file >= impl_->files.size()) return std::nullopt;
    return read_image(impl_->files[impl_->next_file++]);
  }
  cv::Mat bgr;
  if (!impl_->video.read(bgr) || bgr.empty()) return std::nullopt;
  Image img(bgr.cols, bgr.rows);
  cv::Mat rgb(img.height, img.width, CV_8UC3, img.rgb.data());
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return img;
}

long FrameSource::frame_count() const {
  if (!impl_->files.empty()) return static_cast<long>(impl_->files.size());
  const double n = impl_->video.get(cv::CAP_PROP_FRAME_COUNT);
  return n > 0 ? static_cast<long>(n) : -1;
}

double FrameSource::fps() const {
  if (!impl_->files.empty()) return 0;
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
