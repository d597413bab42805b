#pragma once
// 8-bit RGB images and the few drawing helpers contact sheets need. OpenCV
// stays inside image.cpp.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace fxr {

struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // row-major, 3 bytes a pixel
  Image() = default;
  Image(int w, int h, uint8_t fill = 0) : width(w), height(h), rgb(size_t(w) * size_t(h) * 3, fill) {}
  // Requires: 0 <= x < width, 0 <= y < height (unchecked).
  uint8_t* at(int x, int y) { return rgb.data() + (size_t(y) * size_t(width) + size_t(x)) * 3; }
  const uint8_t* at(int x, int y) const { return rgb.data() + (size_t(y) * size_t(width) + size_t(x)) * 3; }
};

// PNG, written atomically; the extension must be .png. Throws fxr::Error for
// another extension, a missing or unwritable folder, or a failed encoding.
void write_png(const Image& img, const std::filesystem::path& path);
std::string encode_png(const Image& img);
// PNG/JPEG/BMP as RGB; with `alpha`, also the alpha channel (255 when none).
// Throws fxr::Error naming the path when it is missing, unreadable or not an
// 8-bit image (with `alpha` a 16-bit file is refused; without, OpenCV reduces
// it to 8 bits). Ensures: *alpha holds width * height bytes, row-major.
Image read_image(const std::filesystem::path& path, std::vector<uint8_t>* alpha = nullptr);
// A texture's PNG or JPEG bytes as 8-bit RGB (16-bit channels keep their
// high byte, alpha is dropped), by the decoder glTF readers use (stb, through
// tinygltf): a damaged image is one fxr::Error naming `what`, nothing printed
// besides (OpenCV's libpng writes its own line to stderr).
Image decode_texture(const std::string& bytes, const std::string& what);

// Dots at points (green when visible, red when not), radius in pixels. Points
// past the end of `visible` count as visible; dots off the image are clipped.
void draw_points(Image& img, std::span<const Eigen::Vector2f> points,
                 std::span<const uint8_t> visible, int radius = 2);
// Dots of one colour (RGB).
void draw_points(Image& img, std::span<const Eigen::Vector2f> points, std::array<uint8_t, 3> rgb, int radius = 2);

// Resampled to w x h (area filter when shrinking, bilinear otherwise).
// Requires: img non-empty, w and h > 0. Ensures: a plain copy when the size is unchanged.
Image resized(const Image& img, int w, int h);
// A Gaussian blur of `sigma` pixels in place (sigma <= 0: unchanged).
void blur(Image& img, double sigma);
// Through a JPEG encoder and back at `quality` (1-100), as a camera or a
// video's compression leaves an image. Throws fxr::Error when OpenCV fails.
void jpeg_roundtrip(Image& img, int quality);

// While it lives, OpenCV's own thread pool (the blurs and colour conversions
// above) runs one thread; the count before is restored after. For work spread
// already over one worker per core, where OpenCV's threads inside every
// worker only contend for the same cores (datagen's renders: 116 -> 133
// samples/s on 2 cores). The results are the same bytes either way.
class OpenCvOneThread {
 public:
  OpenCvOneThread();
  ~OpenCvOneThread();
  OpenCvOneThread(const OpenCvOneThread&) = delete;
  OpenCvOneThread& operator=(const OpenCvOneThread&) = delete;

 private:
  int before_;
};

// Tiles in a grid with a caption under each; every cell has the size of the
// largest tile (a smaller tile sits at its cell's top left). Requires: columns
// >= 1; captions may be fewer than tiles. Throws fxr::Error when tiles is empty.
Image contact_sheet(const std::vector<Image>& tiles, const std::vector<std::string>& captions,
                    int columns, const std::string& title);


// A line chart (loss curves): one polyline per curve, a legend, axes with
// ticks; log-scale y when asked (every y must then be > 0, else fxr::Error).
// Requires: each curve's x and y of one length.
struct Curve {
  std::string label;
  std::vector<double> x, y;
  std::array<uint8_t, 3> rgb{0, 0, 0};
  bool dashed = false;
};
Image line_chart(const std::vector<Curve>& curves, const std::string& title, const std::string& x_label,
                 const std::string& y_label, bool log_y, int width = 900, int height = 560);

}  // namespace fxr
