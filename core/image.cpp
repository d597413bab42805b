#include "core/image.hpp"

#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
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

Image read_image(const std::filesystem::path& path, std::vector<uint8_t>* alpha) {
  const std::string bytes = read_file(path);
  const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  const cv::Mat any = cv::imdecode(raw, alpha ? cv::IMREAD_UNCHANGED : cv::IMREAD_COLOR);
  if (any.empty() || any.depth() != CV_8U) throw Error(path.string() + ": not a readable 8-bit image");
  if (!alpha) return from_bgr(any);
  cv::Mat bgr;
  alpha->assign(size_t(any.rows) * size_t(any.cols), 255);
  if (any.channels() == 4) {
    cv::Mat a(any.rows, any.cols, CV_8UC1, alpha->data());
    cv::extractChannel(any, a, 3);
    cv::cvtColor(any, bgr, cv::COLOR_BGRA2BGR);
  } else if (any.channels() == 1) {
    cv::cvtColor(any, bgr, cv::COLOR_GRAY2BGR);
  } else {
    bgr = any;
  }
  return from_bgr(bgr);
}

Image decode_texture(const std::string& bytes, const std::string& what) {
  tinygltf::Image image;
  std::string err, warn;
  if (bytes.empty() || bytes.size() > size_t(std::numeric_limits<int>::max()) ||
      !tinygltf::LoadImageData(&image, 0, &err, &warn, 0, 0, reinterpret_cast<const unsigned char*>(bytes.data()),
                               static_cast<int>(bytes.size()), nullptr)) {
    throw Error(what + ": not a readable PNG or JPEG image");
  }
  const size_t step = size_t(image.component) * size_t(image.bits / 8), n = size_t(image.width) * size_t(image.height);
  if (image.component < 1 || (image.bits != 8 && image.bits != 16) || image.image.size() != n * step) {
    throw Error(what + ": not a readable PNG or JPEG image");
  }
  Image out(image.width, image.height);
  // A 16-bit channel is stored little-endian: its high byte is the second.
  const size_t high = image.bits == 16 ? 1 : 0, channel = size_t(image.bits / 8);
  for (size_t k = 0; k < n; ++k) {
    for (size_t ch = 0; ch < 3; ++ch) {
      const size_t from = image.component >= 3 ? ch : 0;  // grey (and grey + alpha) to RGB
      out.rgb[3 * k + ch] = image.image[k * step + from * channel + high];
    }
  }
  return out;
}

Image resized(const Image& img, int w, int h) {
  if (w == img.width && h == img.height) return img;
  Image out(w, h);
  const cv::Mat src(img.height, img.width, CV_8UC3, const_cast<uint8_t*>(img.rgb.data()));
  cv::Mat dst(h, w, CV_8UC3, out.rgb.data());
  cv::resize(src, dst, dst.size(), 0, 0, w < img.width ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

void blur(Image& img, double sigma) {
  if (!(sigma > 0)) return;
  cv::Mat m(img.height, img.width, CV_8UC3, img.rgb.data());
  cv::GaussianBlur(m, m, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
}

void jpeg_roundtrip(Image& img, int quality) {
  std::vector<uchar> buf;
  if (!cv::imencode(".jpg", to_bgr(img), buf, {cv::IMWRITE_JPEG_QUALITY, std::clamp(quality, 1, 100)})) {
    throw Error("JPEG encoding failed");
  }
  const cv::Mat back = cv::imdecode(buf, cv::IMREAD_COLOR);
  if (back.empty()) throw Error("JPEG decoding failed");
  img = from_bgr(back);
}

OpenCvOneThread::OpenCvOneThread() : before_(cv::getNumThreads()) { cv::setNumThreads(1); }
OpenCvOneThread::~OpenCvOneThread() { cv::setNumThreads(before_); }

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
  // Cells fit the largest tile; a smaller one sits at its cell's top left.
  int tw = 0, th = 0;
  for (const Image& t : tiles) {
    tw = std::max(tw, t.width);
    th = std::max(th, t.height);
  }
  const int caption_h = std::max(14, th / 10), title_h = 36;
  const int rows = (static_cast<int>(tiles.size()) + columns - 1) / columns;
  cv::Mat sheet(title_h + rows * (th + caption_h), columns * tw, CV_8UC3, cv::Scalar(24, 24, 24));
  cv::putText(sheet, title, {8, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.7, cv::Scalar(235, 235, 235), 1,
              cv::LINE_AA);
  const double scale = std::clamp(tw / 400.0, 0.3, 0.5);
  for (size_t i = 0; i < tiles.size(); ++i) {
    const int r = static_cast<int>(i) / columns, col = static_cast<int>(i) % columns;
    const int x = col * tw, y = title_h + r * (th + caption_h);
    const Image& t = tiles[i];
    cv::Mat tile_rgb(t.height, t.width, CV_8UC3, const_cast<uint8_t*>(t.rgb.data()));
    cv::cvtColor(tile_rgb, sheet(cv::Rect(x, y, t.width, t.height)), cv::COLOR_RGB2BGR);
    if (i < captions.size()) {
      cv::putText(sheet, captions[i], {x + 4, y + th + caption_h - 4}, cv::FONT_HERSHEY_SIMPLEX,
                  scale, cv::Scalar(220, 220, 220), 1, cv::LINE_AA);
    }
  }
  return from_bgr(sheet);
}

}  // namespace fxr

namespace fxr {

Image line_chart(const std::vector<Curve>& curves, const std::string& title, const std::string& x_label,
                 const std::string& y_label, bool log_y, int width, int height) {
  // Drawn in RGB directly (colours are given as RGB; the PNG writer swaps).
  Image img(width, height, 255);
  cv::Mat m(height, width, CV_8UC3, img.rgb.data());
  const int left = 90, right = 180, top = 56, bottom = 60;
  const int pw = width - left - right, ph = height - top - bottom;
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  auto ty = [&](double y) { return log_y ? std::log10(y) : y; };
  for (const auto& c : curves) {
    for (size_t i = 0; i < c.x.size(); ++i) {
      if (log_y && !(c.y[i] > 0)) throw Error("line_chart: log scale needs y > 0 ('" + c.label + "')");
      x0 = std::min(x0, c.x[i]);
      x1 = std::max(x1, c.x[i]);
      y0 = std::min(y0, ty(c.y[i]));
      y1 = std::max(y1, ty(c.y[i]));
    }
  }
  if (x0 > x1) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (x1 - x0 < 1e-12) x1 = x0 + 1;
  if (y1 - y0 < 1e-12) y0 -= 0.5, y1 += 0.5;
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad;
  y1 += pad;
  auto px = [&](double x) { return left + static_cast<int>(std::lround((x - x0) / (x1 - x0) * pw)); };
  auto py = [&](double y) { return top + ph - static_cast<int>(std::lround((ty(y) - y0) / (y1 - y0) * ph)); };
  const cv::Scalar black(0, 0, 0), grey(215, 215, 215);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  // Ticks: integer x (epochs), y at decades (log) or 5 even steps.
  const int xstep = std::max(1, static_cast<int>(std::ceil((x1 - x0) / 10)));
  for (int x = static_cast<int>(std::ceil(x0)); x <= static_cast<int>(x1); x += xstep) {
    cv::line(m, {px(x), top}, {px(x), top + ph}, grey, 1);
    cv::putText(m, std::to_string(x), {px(x) - 6, top + ph + 18}, font, 0.45, black, 1, cv::LINE_AA);
  }
  std::vector<double> yticks;
  if (log_y) {
    for (int e = static_cast<int>(std::floor(y0)); e <= static_cast<int>(std::ceil(y1)); ++e)
      for (int mnt : {1, 2, 5}) {
        const double v = std::log10(mnt) + e;
        if (v >= y0 && v <= y1) yticks.push_back(std::pow(10.0, v));
      }
    if (yticks.size() < 3) {  // a narrow range: evenly spaced in log space
      yticks.clear();
      for (int i = 0; i <= 5; ++i) yticks.push_back(std::pow(10.0, y0 + (y1 - y0) * i / 5));
    }
  } else {
    for (int i = 0; i <= 5; ++i) yticks.push_back(y0 + (y1 - y0) * i / 5);
  }
  for (double y : yticks) {
    cv::line(m, {left, py(y)}, {left + pw, py(y)}, grey, 1);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", y);
    cv::putText(m, buf, {8, py(y) + 4}, font, 0.45, black, 1, cv::LINE_AA);
  }
  cv::rectangle(m, {left, top}, {left + pw, top + ph}, black, 1);
  for (size_t c = 0; c < curves.size(); ++c) {
    const auto& cu = curves[c];
    const cv::Scalar col(cu.rgb[0], cu.rgb[1], cu.rgb[2]);
    for (size_t i = 1; i < cu.x.size(); ++i) {
      const cv::Point a(px(cu.x[i - 1]), py(cu.y[i - 1])), b(px(cu.x[i]), py(cu.y[i]));
      if (!cu.dashed) {
        cv::line(m, a, b, col, 2, cv::LINE_AA);
        continue;
      }
      for (int s = 0; s < 8; s += 2) {  // four dashes a segment
        const cv::Point2d d(b - a);
        cv::line(m, a + cv::Point(d * (s / 8.0)), a + cv::Point(d * ((s + 1) / 8.0)), col, 2, cv::LINE_AA);
      }
    }
    for (size_t i = 0; i < cu.x.size(); ++i) cv::circle(m, {px(cu.x[i]), py(cu.y[i])}, 2, col, -1, cv::LINE_AA);
    const int ly = top + 16 + 22 * static_cast<int>(c);
    for (int x = 0; x < 28; x += cu.dashed ? 8 : 28) {
      cv::line(m, {left + pw + 12 + x, ly - 4}, {left + pw + 12 + std::min(28, x + (cu.dashed ? 4 : 28)), ly - 4}, col, 2,
               cv::LINE_AA);
    }
    cv::putText(m, cu.label, {left + pw + 46, ly}, font, 0.45, black, 1, cv::LINE_AA);
  }
  cv::putText(m, title, {8, 22}, font, 0.6, black, 1, cv::LINE_AA);
  cv::putText(m, x_label, {left + pw / 2 - 20, height - 18}, font, 0.5, black, 1, cv::LINE_AA);
  cv::putText(m, y_label + (log_y ? " (log scale)" : ""), {8, top - 12}, font, 0.45, black, 1, cv::LINE_AA);
  return img;
}

}  // namespace fxr
