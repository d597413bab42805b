#pragma once
// Similarity (scale, rotation, translation: "sRT") alignment of 68 landmarks to
// a frontal template in a 128x128 frame, as the network sees them.
#include <Eigen/Core>
#include <array>
#include <span>
#include <string>
#include <vector>

#include "core/character.hpp"

namespace fxr::face {

using Vec2 = Eigen::Vector2f;
using Points68 = std::array<Vec2, kNumLandmarks>;

struct Similarity {
  double scale = 1;
  Eigen::Matrix2d rotation = Eigen::Matrix2d::Identity();
  Eigen::Vector2d translation = Eigen::Vector2d::Zero();
  Vec2 apply(const Vec2& p) const {
    return (scale * (rotation * p.cast<double>()) + translation).cast<float>();
  }
};

// Least-squares similarity taking `from` onto `to` (Umeyama 1991), restricted
// to the indices in `use` (all when empty). Requires >= 2 distinct points.
Similarity fit_similarity(std::span<const Vec2> from, std::span<const Vec2> to,
                          std::span<const int> use = {});

// Landmarks that an expression hardly moves: eye corners, nose, temples. Fitting
// on them keeps expressions (an open jaw, raised brows) visible after alignment.
std::span<const int> rigid_landmarks();

struct AlignmentTemplate {
  int size = 128;
  Points68 points{};
  std::vector<int> fit_indices;  // landmarks the similarity is fitted on
};

// The character's neutral landmarks seen from the front (orthographic, image y
// down), scaled and centred into size x size with `margin` (fraction) around.
AlignmentTemplate make_template(const Character& c, int size = 128, double margin = 0.1,
                                bool fit_all_points = false);

// The 68 points in the template frame.
Points68 align(const Points68& points, const AlignmentTemplate& t);

// The outer eye corners (iBUG 36, the subject's right, and 45): their
// distance is fxr's measure of face size (noise, mouth width, lip gap, the
// head-pose start).
inline constexpr size_t kOuterEyeCorner[2] = {36, 45};
float eye_corner_distance(const Points68& p);  // |p[45] - p[36]|

// 68 points from / into 136 interleaved floats (x0 y0 x1 y1 ...), the layout
// of the dataset's landmark fields and of the network's input.
Points68 points_from(const float* xy);
void write_points(const Points68& points, float* xy);

}  // namespace fxr::face
