#pragma once
// Image crops for the image modules (modules/): grey squares cut from a face
// through its sRT alignment, so a crop covers the same part of every face at
// any size, pose in the image plane, or camera. datagen cuts them from a
// render by the sample's landmarks exactly as retarget cuts them from a video
// frame by the frame's.
#include <cstdint>
#include <string>
#include <vector>

#include "core/image.hpp"
#include "face/align.hpp"

namespace fxr::face {

// eye_right: the subject's right eye (iBUG 36-41); eye_left (42-47) is cut
// mirrored, so it looks like a right eye and one network reads both.
// cheek_right: the cheek between the lower lid, the nostril, the mouth
// corner and the jaw line (a puff bulges the outline and shades the cheek),
// without the lips, whose place differs from face to face; cheek_left
// mirrored, as the eyes. nose: nose and upper lip (a sneer wrinkles the
// bridge and lifts the nostrils and the lip).
enum class CropKind { EyeRight, EyeLeft, CheekRight, CheekLeft, Nose };

std::string crop_name(CropKind k);  // eye_right | eye_left | cheek_right | cheek_left | nose
// Throws fxr::Error naming the text and the kinds for another name.
CropKind parse_crop_name(const std::string& name);
// "eyes,cheeks,nose" (eyes, cheeks: both sides) in this order, without repeats; throws
// fxr::Error naming the unknown item. "" or "none": no crops.
std::vector<CropKind> parse_crop_list(const std::string& list);

// The square a crop covers, in the alignment template's frame.
struct CropRegion {
  Vec2 centre = Vec2::Zero();
  float side = 1;
  bool mirror = false;  // x flipped about the centre
};
// From the template's own landmarks, so any character's template places it.
CropRegion crop_region(CropKind k, const AlignmentTemplate& t);

// size x size grey bytes (luminance) of the image under the region, through
// the inverse of `to_template` (image -> template, as fit_similarity gives),
// each pixel the mean of a grid of bilinear samples fine enough for the
// image's resolution (no aliasing from a large face). Points off the image
// read its nearest edge pixel: a face at the border is padded, never read
// out of bounds. Requires: size > 0, out holds size * size bytes, img non-empty.
void cut_crop(const Image& img, const Similarity& to_template, const CropRegion& region, int size, uint8_t* out);

// The bilinear grey level (luminance, 0-255) at a sub-pixel position,
// clamped to the image. Requires: img non-empty.
float grey_at(const Image& img, float x, float y);

// What a module network sees: the crop's bytes less their mean, over their
// standard deviation (at least 1 grey level), so exposure and skin tone do
// not reach it. out holds n floats.
void standardise_crop(const uint8_t* crop, size_t n, float* out);

}  // namespace fxr::face
