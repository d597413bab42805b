#include "face/detector.hpp"

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>

#include "core/atomic_file.hpp"
#include "core/error.hpp"

// dlib's generic image interface over fxr::Image (read-only, no copy).
namespace fxr::face {
struct RgbView {
  const Image* img;
};
inline long num_rows(const RgbView& v) { return v.img->height; }
inline long num_columns(const RgbView& v) { return v.img->width; }
inline const void* image_data(const RgbView& v) { return v.img->rgb.data(); }
inline long width_step(const RgbView& v) { return v.img->width * 3; }
}  // namespace fxr::face

namespace dlib {
template <>
struct image_traits<fxr::face::RgbView> {
  typedef rgb_pixel pixel_type;
};
}  // namespace dlib

namespace fxr::face {

// dlib's frontal face detector, serialised at build time (the generated
// frontal_face_detector.cpp; face/embed_detector.cpp says why).
extern const unsigned char kFrontalFaceDetector[];
extern const size_t kFrontalFaceDetectorSize;

namespace {
dlib::frontal_face_detector embedded_detector() {
  std::istringstream in(std::string(reinterpret_cast<const char*>(kFrontalFaceDetector), kFrontalFaceDetectorSize));
  dlib::frontal_face_detector d;
  dlib::deserialize(d, in);
  return d;
}
}  // namespace

struct FaceDetector::Impl {
  dlib::frontal_face_detector detector = embedded_detector();
};

FaceDetector::FaceDetector() : impl_(std::make_unique<Impl>()) {}
FaceDetector::~FaceDetector() = default;
FaceDetector::FaceDetector(FaceDetector&&) noexcept = default;

std::vector<FaceBox> FaceDetector::detect_all(const Image& img, double scale) const {
  std::vector<dlib::rect_detection> dets;
  if (scale == 1.0) {
    impl_->detector(RgbView{&img}, dets, 0.0);
  } else {
    dlib::array2d<dlib::rgb_pixel> resized(std::lround(img.height * scale), std::lround(img.width * scale));
    dlib::resize_image(RgbView{&img}, resized);
    impl_->detector(resized, dets, 0.0);
  }
  const auto f = static_cast<float>(1.0 / scale);
  std::vector<FaceBox> boxes;
  for (const auto& d : dets) {
    boxes.push_back({f * static_cast<float>(d.rect.left()), f * static_cast<float>(d.rect.top()),
                     f * static_cast<float>(d.rect.right()), f * static_cast<float>(d.rect.bottom()),
                     d.detection_confidence});
  }
  // Most confident first; ties (equal scores) keep dlib's order.
  std::stable_sort(boxes.begin(), boxes.end(), [](const FaceBox& a, const FaceBox& b) { return a.score > b.score; });
  return boxes;
}

std::optional<FaceBox> FaceDetector::detect(const Image& img, double scale) const {
  const std::vector<FaceBox> all = detect_all(img, scale);
  if (all.empty()) return std::nullopt;
  return all.front();
}

// dlib's shape_predictor (its cascade of regression-tree forests, read from
// the same file) without its last step: dlib rounds the 68 points to whole
// pixels (full_object_detection holds integer points), which on a face 150
// px wide is ~0.2 px of noise in the network's 128 frame, the size of many
// expressions' motion. The features are dlib's own code (impl::); the trees
// are laid out flat (below), and the points keep their fractions.
//
// Why flat: the 68-point model is 15 levels of 500 trees with 32 leaves of
// 136 floats, 130 MB, each leaf its own heap block in dlib's layout. A frame
// adds one leaf of every tree, 4 MB read from all over that, and dlib's loop
// waits on each leaf in turn: it was a third of retarget's time (3 ms a
// frame). Here each level's leaves sit in one array, every tree's leaf is
// found first (the features are fixed for the level), and the sum fetches a
// few leaves ahead. Same additions in the same order: the same points.
struct LandmarkPredictor::Impl {
  struct Split {
    uint32_t idx1, idx2;  // feature indices
    float thresh;
  };
  struct Level {
    std::vector<Split> splits;                       // every tree's, tree after tree
    std::vector<float> leaves;                       // every tree's leaves, kDims floats each
    std::vector<uint32_t> split_begin, leaf_begin;   // per tree (split_begin: one more, the end)
  };
  static constexpr size_t kDims = 2 * kNumLandmarks;
  dlib::matrix<float, 0, 1> initial_shape;
  std::vector<Level> levels;
  std::vector<std::vector<unsigned long>> anchor_idx;
  std::vector<std::vector<dlib::vector<float, 2>>> deltas;
  unsigned long num_parts() const { return initial_shape.size() / 2; }

  // dlib's vector<vector<regression_tree>>, read straight into the flat
  // arrays from the file's bytes at `at` (dlib's own deserialiser gives every
  // leaf a heap block of its own and reads each number through the stream:
  // 0.73 s for the 33 million floats; this reads them in a fraction of it).
  // The same serialisation dlib 19.24 writes (dlib/serialize.h): integers as
  // a control byte (the byte count, 0x80 for a negative) and that many
  // little-endian bytes; floats as float_details, an int64 mantissa and an
  // int16 exponent, whose value is ldexp(float(mantissa), exponent); a
  // vector as its size then its items; a tree as its splits (idx1, idx2,
  // thresh) then its leaves (each a column matrix: -rows, -columns, floats).
  // Returns the offset after the forests. The splits' features are checked
  // against the levels' sizes once those are read (check_features).
  size_t read_forests(const std::string& bytes, size_t at) {
    const auto byte = [&]() -> unsigned char {
      if (at >= bytes.size()) throw dlib::serialization_error("the file ends inside the trees");
      return static_cast<unsigned char>(bytes[at++]);
    };
    const auto magnitude = [&](unsigned char size, size_t most) {
      if (size == 0 || size > most) throw dlib::serialization_error("an integer of " + std::to_string(size) + " bytes");
      uint64_t v = 0;
      for (unsigned i = 0; i < size; ++i) v |= uint64_t{byte()} << (8 * i);
      return v;
    };
    const auto unsigned_int = [&]() { return magnitude(byte() & 0x8F, 8); };
    // A count of items, each at least a byte: no larger than what is left.
    const auto count = [&]() {
      const uint64_t n = unsigned_int();
      if (n > bytes.size() - at) throw dlib::serialization_error("a count larger than the file");
      return n;
    };
    const auto signed_int = [&](size_t most) {
      const unsigned char c = byte();
      const uint64_t v = magnitude(c & 0x0F, most);
      if (v > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
        throw dlib::serialization_error("an integer out of range");
      }
      return (c & 0x80) ? -static_cast<int64_t>(v) : static_cast<int64_t>(v);
    };
    const auto real = [&]() -> float {
      if (at < bytes.size() && (static_cast<unsigned char>(bytes[at]) & 0x70) != 0) {
        throw dlib::serialization_error("floats in dlib's old text format");
      }
      const int64_t mantissa = signed_int(8);
      const auto exponent = static_cast<int16_t>(signed_int(2));
      // float(mantissa) * 2^exponent is ldexp's value wherever 2^exponent is a
      // normal float (both are the correctly rounded product); ldexp is a
      // third of the load where it is called for every float.
      if (exponent >= -126 && exponent <= 127) {
        return static_cast<float>(mantissa) * std::bit_cast<float>(static_cast<uint32_t>(exponent + 127) << 23);
      }
      if (exponent < dlib::float_details::is_inf) return std::ldexp(static_cast<float>(mantissa), exponent);
      if (exponent == dlib::float_details::is_inf) return std::numeric_limits<float>::infinity();
      if (exponent == dlib::float_details::is_ninf) return -std::numeric_limits<float>::infinity();
      return std::numeric_limits<float>::quiet_NaN();
    };
    levels.resize(count());
    for (Level& level : levels) {
      const uint64_t trees = count();
      for (uint64_t t = 0; t < trees; ++t) {
        level.split_begin.push_back(static_cast<uint32_t>(level.splits.size()));
        level.leaf_begin.push_back(static_cast<uint32_t>(level.leaves.size() / kDims));
        const uint64_t splits = count();
        // Room for the level's leaves, judged from its first tree (each float
        // takes at least 4 bytes of the file: no more than what is left).
        if (t == 0) level.leaves.reserve(std::min(trees * (splits + 1) * kDims, (bytes.size() - at) / 4));
        for (uint64_t i = 0; i < splits; ++i) {
          const uint64_t idx1 = unsigned_int(), idx2 = unsigned_int();
          if (idx1 > UINT32_MAX || idx2 > UINT32_MAX) throw dlib::serialization_error("a split's feature is out of range");
          level.splits.push_back({static_cast<uint32_t>(idx1), static_cast<uint32_t>(idx2), real()});
        }
        if (unsigned_int() != splits + 1) throw dlib::serialization_error("a tree is not full");
        for (uint64_t i = 0; i <= splits; ++i) {
          const int64_t rows = signed_int(8), columns = signed_int(8);
          if (std::abs(rows) != static_cast<int64_t>(kDims) || std::abs(columns) != 1) {
            throw dlib::serialization_error("a leaf is not 68 points");
          }
          for (size_t j = 0; j < kDims; ++j) level.leaves.push_back(real());
        }
      }
      level.split_begin.push_back(static_cast<uint32_t>(level.splits.size()));
    }
    return at;
  }

  // What the walk relies on and read_forests could not check: every split
  // reads a feature its level has.
  void check_features() const {
    for (size_t l = 0; l < levels.size(); ++l) {
      for (const Split& s : levels[l].splits) {
        if (s.idx1 >= deltas[l].size() || s.idx2 >= deltas[l].size()) {
          throw dlib::serialization_error("a split's feature is out of range");
        }
      }
    }
  }
};

// A stream over bytes in memory that says where it is: dlib reads the
// model's small parts through it, read_forests the trees between them.
class MemoryStream : public std::streambuf {
 public:
  explicit MemoryStream(std::string& bytes) { setg(bytes.data(), bytes.data(), bytes.data() + bytes.size()); }
  size_t offset() const { return static_cast<size_t>(gptr() - eback()); }
  void seek(size_t offset) { setg(eback(), eback() + offset, egptr()); }
};

LandmarkPredictor::LandmarkPredictor(const std::filesystem::path& model) : impl_(std::make_unique<Impl>()) {
  if (!std::filesystem::is_regular_file(model)) {
    throw Error(model.string() + ": no such landmark model (install libdlib-data)");
  }
  try {
    std::string bytes = read_file(model);
    // dlib::shape_predictor's serialisation, version 1, field by field.
    MemoryStream buffer(bytes);
    std::istream in(&buffer);
    int version = 0;
    dlib::deserialize(version, in);
    if (version != 1) throw dlib::serialization_error("unexpected shape_predictor version " + std::to_string(version));
    dlib::deserialize(impl_->initial_shape, in);
    if (impl_->initial_shape.size() != static_cast<long>(Impl::kDims)) {
      throw Error(model.string() + ": predicts " + std::to_string(impl_->num_parts()) + " points, fxr needs 68");
    }
    buffer.seek(impl_->read_forests(bytes, buffer.offset()));
    dlib::deserialize(impl_->anchor_idx, in);
    dlib::deserialize(impl_->deltas, in);
    if (impl_->levels.size() != impl_->anchor_idx.size() || impl_->levels.size() != impl_->deltas.size()) {
      throw dlib::serialization_error("cascade sizes differ");
    }
    impl_->check_features();
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {  // dlib's serialization_error, or a corrupt size's bad_alloc
    throw Error(model.string() + ": not a dlib shape predictor (" + e.what() + ")");
  }
}

LandmarkPredictor::~LandmarkPredictor() = default;

Points68 LandmarkPredictor::predict(const Image& img, const FaceBox& b) const {
  const dlib::rectangle rect(std::lround(b.left), std::lround(b.top), std::lround(b.right), std::lround(b.bottom));
  const Impl& m = *impl_;
  // dlib::shape_predictor::operator(), as in dlib 19.24.
  dlib::matrix<float, 0, 1> shape = m.initial_shape;
  std::vector<float> features;
  std::vector<const float*> leaf;
  constexpr size_t kAhead = 16;  // leaves fetched ahead of the sum
  for (size_t l = 0; l < m.levels.size(); ++l) {
    const Impl::Level& level = m.levels[l];
    dlib::impl::extract_feature_pixel_values(RgbView{&img}, rect, shape, m.initial_shape, m.anchor_idx[l], m.deltas[l],
                                             features);
    // Each tree's leaf: dlib's walk (left when f[idx1] - f[idx2] > thresh).
    const size_t trees = level.leaf_begin.size();
    leaf.resize(trees);
    for (size_t t = 0; t < trees; ++t) {
      const Impl::Split* s = level.splits.data() + level.split_begin[t];
      const size_t n = level.split_begin[t + 1] - level.split_begin[t];
      size_t i = 0;
      while (i < n) i = features[s[i].idx1] - features[s[i].idx2] > s[i].thresh ? 2 * i + 1 : 2 * i + 2;
      leaf[t] = level.leaves.data() + (level.leaf_begin[t] + (i - n)) * Impl::kDims;
    }
    float* out = &shape(0);
    for (size_t t = 0; t < trees; ++t) {
      if (t + kAhead < trees) {
        for (size_t c = 0; c < Impl::kDims; c += 16) __builtin_prefetch(leaf[t + kAhead] + c, 0, 2);
      }
      const float* v = leaf[t];
      for (size_t j = 0; j < Impl::kDims; ++j) out[j] += v[j];
    }
  }
  const dlib::point_transform_affine to_image = dlib::impl::unnormalizing_tform(rect);
  Points68 out{};
  for (unsigned i = 0; i < kNumLandmarks; ++i) {
    const dlib::dpoint p = to_image(dlib::impl::location(shape, i));
    out[i] = Vec2(static_cast<float>(p.x()), static_cast<float>(p.y()));
  }
  return out;
}

}  // namespace fxr::face
