#include "core/image.hpp"

#include <algorithm>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/atomic_file.hpp"
#include "core/error.hpp"

namespace fxr {
namespace {

// OpenCV wants BGR; our images are RGB. A view plus a channel swap.
cv::Mat to_bgr(const Image& img) {
  cv::Mat rgb(img.height, img.width, CV_8UC3, const_cast<uint8_t*>(img.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

Image from_bgr(const cv::Mat& bgr) {
  Image img(bgr.cols, bgr.rows);
  cv::Mat rgb(img.height, img.width, CV_8UC3, img.rgb.data());
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return img;
}

}  // namespace

std::string encode_png(const Image& img) {
  std::vector<uchar> buf;
  if (!cv::imencode(".png", to_bgr(img), buf)) throw Error("PNG encoding failed");
  return std::string(buf.begin(), buf.end());
}

void write_png(const Image& img, const std::filesystem::path& path) {
  if (path.extension() != ".png") throw Error(path.string() + ": output must be a .png file");
  write_file_atomic(path, encode_png(img));
}

Image read_image(const std::filesystem::path& path) {
  const std::string bytes = read_file(path);
  const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  const cv::Mat bgr = cv::imdecode(raw, cv::IMREAD_COLOR);
  if (bgr.empty()) throw Error(path.string() + ": not a readable image");
  return from_bgr(bgr);
}

void draw_points(Image& img, std::span<const Eigen::Vector2f> points,
                 std::span<const uint8_t> visible, int radius) {
  cv::Mat rgb(img.height, img.width, CV_8UC3, img.rgb.data());
  for (size_t i = 0; i < points.size(); ++i) {
    const bool vis = i >= visible.size() || visible[i];
    const cv::Scalar colour = vis ? cv::Scalar(40, 255, 40) : cv::Scalar(255, 40, 40);
    cv::circle(rgb, cv::Point2f(points[i].x(), points[i].y()), radius, colour, cv::FILLED,
               cv::LINE_AA);
  }
}

void draw_points(Image& img, std::span<const Eigen::Vector2f> points, std::array<uint8_t, 3> c, int radius) {
  cv::Mat rgb(img.height, img.width, CV_8UC3, img.rgb.data());
  for (const auto& p : points) {
    cv::circle(rgb, cv::Point2f(p.x(), p.y()), radius, cv::Scalar(c[0], c[1], c[2]), cv::FILLED, cv::LINE_AA);
  }
}

Image contact_sheet(const std::vector<Image>& tiles, const std::vector<std::string>& captions,
                    int columns, const std::string& title) {
  if (tiles.empty()) throw Error("contact sheet without tiles");
  const int tw = tiles[0].width, th = tiles[0].height;
  const int caption_h = std::max(14, th / 10), title_h = 36;
  const int rows = (static_cast<int>(tiles.size()) + columns - 1) / columns;
  cv::Mat sheet(title_h + rows * (th + caption_h), columns * tw, CV_8UC3, cv::Scalar(24, 24, 24));
  cv::putText(sheet, title, {8, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.7, cv::Scalar(235, 235, 235), 1,
              cv::LINE_AA);
  const double scale = std::clamp(tw / 400.0, 0.3, 0.5);
  for (size_t i = 0; i < tiles.size(); ++i) {
    const int r = static_cast<int>(i) / columns, col = static_cast<int>(i) % columns;
    const int x = col * tw, y = title_h + r * (th + caption_h);
    cv::Mat tile_rgb(th, tw, CV_8UC3, const_cast<uint8_t*>(tiles[i].rgb.data()));
    cv::cvtColor(tile_rgb, sheet(cv::Rect(x, y, tw, th)), cv::COLOR_RGB2BGR);
    if (i < captions.size()) {
      cv::putText(sheet, captions[i], {x + 4, y + th + caption_h - 4}, cv::FONT_HERSHEY_SIMPLEX,
                  scale, cv::Scalar(220, 220, 220), 1, cv::LINE_AA);
    }
  }
  return from_bgr(sheet);
}

}  // namespace fxr
