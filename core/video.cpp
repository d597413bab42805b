#include "core/video.hpp"

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <vector>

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

FrameSource::FrameSource(const std::filesystem::path& input) : impl_(std::make_unique<Impl>()) {
  namespace fs = std::filesystem;
  if (!fs::exists(input)) throw Error(input.string() + ": no such file or directory");
  if (fs::is_directory(input)) {
    for (const auto& e : fs::directory_iterator(input)) {
      if (e.is_regular_file() && is_image(e.path())) impl_->files.push_back(e.path());
    }
    std::sort(impl_->files.begin(), impl_->files.end());
    if (impl_->files.empty()) throw Error(input.string() + ": no images (.png, .jpg) in this folder");
  } else if (is_image(input)) {
    impl_->files.push_back(input);
  } else if (!impl_->video.open(input.string(), cv::CAP_FFMPEG)) {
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

}  // namespace fxr
