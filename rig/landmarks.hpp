#pragma once
// The 68 iBUG landmark vertices of any head, found the way the detector sees
// it: the neutral face rendered at several poses, dlib's points cast back
// onto the mesh along their camera rays, and per point the vertex nearest the
// median of its hits. The jaw contour comes from the frontal views (on turned
// views dlib puts it on the silhouette) and its substitutes from the views
// that turn each side towards the camera. Eyeballs without eye meshes come
// from the lids. A first pass renders the face without painted lips and
// brows (they are painted from the landmarks); a second renders it painted
// from the first pass's points, as datagen will.
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "core/character.hpp"
#include "core/image.hpp"
#include "face/detector.hpp"

namespace fxr::rig {

struct PlacedPoint {
  uint32_t vertex = 0;
  float spread_mm = 0;  // median distance of the views' hits from the vertex
  int views = 0;        // views whose ray for this point hit the face
};

struct Placement {
  std::array<PlacedPoint, kNumLandmarks> points{};
  int views = 0, faces = 0;  // views rendered (last pass), views where dlib found the face
  float eye_corners_mm = 0;  // outer eye corner distance (36-45): the head's scale check
  bool eyes_from_lids = false;
};

// Places c.landmarks, c.jaw_*_substitutes, c.eyes (from the lids when the
// character has no sclera parts) and c.head_centre. Throws fxr::Error when
// dlib finds the face in fewer than 3 views, or when the eye corners are not
// 6-14 cm apart (not a human head in metres).
Placement place_landmarks(Character& c, const face::LandmarkPredictor& predictor, unsigned threads);

// Overrides from a JSON file {"landmarks": {"30": 1234, ...},
// "jaw_right_substitutes": {"0": 99}, "jaw_left_substitutes": {...}}
// (iBUG index or substitute index -> vertex id). Returns how many points it
// set. Throws fxr::Error naming the file and the entry that is wrong.
int apply_landmark_overrides(Character& c, const std::filesystem::path& file);

// Three views (yaw -25, 0, 25) of the painted neutral face, the character's
// landmarks drawn green (hidden ones red) and dlib's points on the same
// render blue, side by side; `size` pixels each.
Image landmark_preview(const Character& c, const face::LandmarkPredictor& predictor, int size, unsigned threads);

}  // namespace fxr::rig
