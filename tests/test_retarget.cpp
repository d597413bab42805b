// Stage tests of the retargeting pipeline, media-pipeline style: each stage
// fed a synthetic input whose right output is known.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

#include "core/appearance.hpp"
#include "core/gltf_io.hpp"
#include "datagen/reasonable.hpp"
#include "render/camera.hpp"
#include "retarget/calibration.hpp"
#include "retarget/evaluate.hpp"
#include "retarget/eyes.hpp"
#include "retarget/outputs.hpp"
#include "retarget/pipeline.hpp"
#include "retarget/vmc.hpp"
#include "test_util.hpp"

namespace fxr::retarget {
namespace {

using face::Points68;
using face::Vec2;

// A face whose eyes (30 px wide, at y = 100) have the given openness; nose
// bridge above the tip, so "up" is -y.
Points68 face_with_eyes(double left, double right) {
  Points68 p;
  p.fill(Vec2(140, 140));
  auto eye = [&p](int outer, int uo, int ui, int inner, int li, int lo, float x_outer, float x_inner, double o) {
    const float half = static_cast<float>(0.5 * o * 30.0);
    const float a = x_outer + (x_inner - x_outer) / 3, b = x_outer + 2 * (x_inner - x_outer) / 3;
    p[size_t(outer)] = {x_outer, 100};
    p[size_t(inner)] = {x_inner, 100};
    p[size_t(uo)] = {a, 100 - half};
    p[size_t(ui)] = {b, 100 - half};
    p[size_t(lo)] = {a, 100 + half};
    p[size_t(li)] = {b, 100 + half};
  };
  eye(36, 37, 38, 39, 40, 41, 100, 130, right);  // subject's right: image left
  eye(45, 44, 43, 42, 47, 46, 180, 150, left);
  p[27] = {140, 95};
  p[30] = {140, 130};
  return p;
}

TEST(Blink, OpennessIsTheEyeAspectRatio) {
  const Points68 p = face_with_eyes(0.3, 0.12);
  EXPECT_NEAR(eye_openness(p, kLeft), 0.3, 1e-6);
  EXPECT_NEAR(eye_openness(p, kRight), 0.12, 1e-6);
}

// A known pattern (blinks of both eyes, a wink of the left) on actors with
// wide and with narrow eyes: after calibration the blinks come back, and a
// narrow open eye does not read as half closed.
// Eyes opened wide for seconds (brows up, cap13's first 4 s) are not the
// actor's natural opening: they must not lift the open centre so far that
// the eye, open as usual again, reads half shut; a blink still reads in full.
TEST(Blink, AWideEyedStretchDoesNotMakeTheUsualOpeningReadAsABlink) {
  auto run = [](const BlinkCalibrator::Options& o) {
    BlinkCalibrator eye(o);
    for (int f = 0; f < 30; ++f) eye.update(0.3);
    for (int f = 0; f < 10; ++f) eye.update(0.2);   // a slow blink: the closed centre
    for (int f = 0; f < 120; ++f) eye.update(0.4);  // wide open
    double usual = 0;
    for (int f = 0; f < 10; ++f) usual = std::max(usual, eye.update(0.3));
    return std::pair{usual, eye.update(0.12)};
  };
  const auto [usual, blink] = run({});
  EXPECT_LT(usual, 0.02);
  EXPECT_GT(blink, 0.9);
  BlinkCalibrator::Options averaged;
  averaged.wide = 10;  // every open frame at full weight, as before
  EXPECT_GT(run(averaged).first, 0.2) << "averaged in, the wide stretch made the usual opening a quarter blink";
}

TEST(Blink, CalibrationGivesTheBlinksBackPerEyeForWideAndNarrowEyes) {
  for (const double open : {0.32, 0.2}) {
    BlinkCalibrator left, right;
    int open_frames = 0, open_high = 0;
    double open_sum = 0;
    for (int f = 0; f < 400; ++f) {
      const bool blink = (f >= 60 && f < 63) || (f >= 150 && f < 153) || (f >= 300 && f < 303);
      const bool wink = f >= 220 && f < 223;
      const double jitter = 0.04 * open * std::sin(0.7 * f);  // natural variation, +-4%
      const double shut = 0.25 * open;
      const Points68 p = face_with_eyes(blink || wink ? shut : open + jitter, blink ? shut : open + jitter);
      const double bl = left.update(eye_openness(p, kLeft)), br = right.update(eye_openness(p, kRight));
      if (blink) {
        EXPECT_GT(bl, 0.9) << "open " << open << " frame " << f;
        EXPECT_GT(br, 0.9) << "open " << open << " frame " << f;
      } else if (wink) {
        EXPECT_GT(bl, 0.9) << "open " << open << " frame " << f;
        EXPECT_LT(br, 0.1) << "open " << open << " frame " << f;
      } else if (f > 5) {
        ++open_frames;
        open_sum += bl + br;
        open_high += (bl > 0.2 || br > 0.2) ? 1 : 0;
      }
    }
    EXPECT_EQ(open_high, 0) << "open " << open;
    EXPECT_LT(open_sum / (2 * open_frames), 0.02) << "open " << open;
    EXPECT_NEAR(left.open_centre(), open, 0.01 * open);
    EXPECT_NEAR(left.closed_centre(), 0.25 * open, 0.01 * open);
  }
}

TEST(Gaze, OffsetHasTheRightSignAndSize) {
  const Points68 p = face_with_eyes(0.3, 0.3);
  // Right eye: outer corner at x 100, mid-point 115. 3 px towards the outer
  // corner is +0.1 eye widths; 2 px up (towards the brows) is +2/30.
  GazeOffset g = gaze_offset(p, kRight, Vec2(112, 98));
  EXPECT_NEAR(g.horizontal, 0.1, 1e-6);
  EXPECT_NEAR(g.vertical, 2.0 / 30, 1e-6);
  // Left eye: outer corner at x 180, mid-point 165; towards the nose, down.
  g = gaze_offset(p, kLeft, Vec2(162, 103));
  EXPECT_NEAR(g.horizontal, -0.1, 1e-6);
  EXPECT_NEAR(g.vertical, -0.1, 1e-6);
  // A rolled head: the same eye offsets in a rotated frame give the same numbers.
  const Eigen::Rotation2Df rot(0.4f);
  Points68 q = p;
  for (auto& x : q) x = rot * x;
  g = gaze_offset(q, kLeft, rot * Vec2(162, 103));
  EXPECT_NEAR(g.horizontal, -0.1, 1e-5);
  EXPECT_NEAR(g.vertical, -0.1, 1e-5);

  GazeCalibrator::Options o;
  o.calibrate = false;
  o.zero = {};
  o.in_range = o.out_range = 0.2;
  o.up_range = o.down_range = 0.12;
  GazeCalibrator fixed(o);
  GazeWeights w = fixed.update({0.1, 0.06}, 0.0);  // half of each range
  EXPECT_FLOAT_EQ(w.out, 0.5f);
  EXPECT_FLOAT_EQ(w.in, 0.0f);
  EXPECT_FLOAT_EQ(w.up, 0.5f);
  EXPECT_FLOAT_EQ(w.down, 0.0f);
  w = fixed.update({-0.3, -0.24}, 0.0);  // beyond the range: 1
  EXPECT_FLOAT_EQ(w.in, 1.0f);
  EXPECT_FLOAT_EQ(w.down, 1.0f);
  EXPECT_FLOAT_EQ(fixed.update({0.1, 0.0}, 0.25).out, 0.25f);  // closing: suppressed
  EXPECT_FLOAT_EQ(fixed.update({0.1, 0.0}, 0.5).out, 0.0f);

  // A fixed zero (a photo's prior): offsets are measured from it, and each
  // direction has its own range.
  o.zero = {0.02, 0.1};
  o.up_range = 0.1;
  o.down_range = 0.05;
  GazeCalibrator prior(o);
  w = prior.update({0.02, 0.1}, 0.0);
  EXPECT_FLOAT_EQ(std::max({w.in, w.out, w.up, w.down}), 0.0f);
  EXPECT_FLOAT_EQ(prior.update({0.02, 0.15}, 0.0).up, 0.5f);
  EXPECT_FLOAT_EQ(prior.update({0.02, 0.075}, 0.0).down, 0.5f);
  EXPECT_FLOAT_EQ(prior.update({-0.08, 0.1}, 0.0).in, 0.5f);

  // Calibrated: an actor whose iris rests 0.04 out and 0.03 down reads as
  // centred there, and a look is measured from that rest.
  GazeCalibrator::Options running;
  running.out_range = 0.2;
  GazeCalibrator calibrated(running);
  for (int i = 0; i < 200; ++i) calibrated.update({0.04, -0.03}, 0.0);
  w = calibrated.update({0.04, -0.03}, 0.0);
  EXPECT_LT(std::max({w.in, w.out, w.up, w.down}), 0.03f);
  w = calibrated.update({0.14, -0.03}, 0.0);
  EXPECT_NEAR(w.out, 0.5f, 0.03f);
}

TEST(Gaze, ParallaxOfATurnedHeadIsRemovedPerEye) {
  // yaw 30 deg: sin = 0.5. The face turns to the subject's left: the Left
  // eye's iris shifts towards its outer corner (+), the Right eye's inwards.
  const Parallax p{0.1, 0.2};
  const GazeOffset g{0.3, 0.4};
  GazeOffset l = remove_parallax(g, kLeft, {30, 0, 0}, p), r = remove_parallax(g, kRight, {30, 0, 0}, p);
  EXPECT_NEAR(l.horizontal, 0.25, 1e-12);
  EXPECT_NEAR(r.horizontal, 0.35, 1e-12);
  EXPECT_NEAR(l.vertical, 0.4, 1e-12);
  // Chin up (pitch > 0) lifts both irises against the corners.
  l = remove_parallax(g, kLeft, {0, -30, 0}, p);
  EXPECT_NEAR(l.vertical, 0.5, 1e-12);
  EXPECT_NEAR(l.horizontal, 0.3, 1e-12);
  // No parallax, no change.
  r = remove_parallax(g, kRight, {25, 10, 3}, {});
  EXPECT_EQ(r.horizontal, 0.3);
  EXPECT_EQ(r.vertical, 0.4);
}

TEST(Gaze, BothEyesShareOneGazeWeightedByTheirSizeAndOpening) {
  const Points68 p = face_with_eyes(0.3, 0.3);  // both eyes 30 px wide
  std::array<EyeModule::Reading, 2> e;
  for (auto& r : e) {
    r.iris = Vec2(0, 0);
    r.keep = 1;
  }
  // The Left eye reads 0.6 out (to the subject's left), the Right 0.2 in (also
  // to the left) and 0.4 up: one gaze, 0.4 to the left and 0.2 up.
  e[kLeft].open_gaze = {0, 0.6f, 0, 0};
  e[kRight].open_gaze = {0.2f, 0, 0.4f, 0};
  conjugate_gaze(e, p);
  EXPECT_NEAR(e[kLeft].gaze.out, 0.4f, 1e-6);
  EXPECT_NEAR(e[kRight].gaze.in, 0.4f, 1e-6);
  EXPECT_EQ(e[kLeft].gaze.in, 0.0f);
  EXPECT_EQ(e[kRight].gaze.out, 0.0f);
  EXPECT_NEAR(e[kLeft].gaze.up, 0.2f, 1e-6);
  EXPECT_NEAR(e[kRight].gaze.up, 0.2f, 1e-6);
  // A closing eye counts less and is faded: keep 0.5 on the Right.
  e[kRight].keep = 0.5;
  conjugate_gaze(e, p);
  const float across = (0.6f + 0.5f * 0.2f) / 1.5f;
  EXPECT_NEAR(e[kLeft].gaze.out, across, 1e-6);
  EXPECT_NEAR(e[kRight].gaze.in, 0.5f * across, 1e-6);
  // Neither eye has an iris: nothing changes.
  std::array<EyeModule::Reading, 2> none;
  none[kLeft].gaze = {0.1f, 0, 0, 0};
  conjugate_gaze(none, p);
  EXPECT_EQ(none[kLeft].gaze.in, 0.1f);
}

// Two eyes far apart across (more than kGazeDisagree) are not one gaze:
// the reading nearer ahead, or ahead where they point apart; an eye that
// does not count (keep 0) has no say.
TEST(Gaze, EyesThatDisagreeAcrossTakeTheReadingNearerAhead) {
  const Points68 p = face_with_eyes(0.3, 0.3);
  std::array<EyeModule::Reading, 2> e;
  for (auto& r : e) {
    r.iris = Vec2(0, 0);
    r.keep = 1;
  }
  auto across = [&] { return e[kLeft].gaze.out - e[kLeft].gaze.in; };  // + to the subject's left
  // Left 0.9 to the left, Right 0.2 to the left: 0.2, not their mean 0.55.
  e[kLeft].open_gaze = {0, 0.9f, 0, 0};
  e[kRight].open_gaze = {0.2f, 0, 0.1f, 0};
  conjugate_gaze(e, p);
  EXPECT_NEAR(across(), 0.2f, 1e-6);
  EXPECT_NEAR(e[kRight].gaze.in, 0.2f, 1e-6);
  EXPECT_NEAR(e[kLeft].gaze.up, 0.05f, 1e-6);  // the vertical is still their mean
  // Left ahead, Right 0.7 to the subject's right (out): ahead.
  e[kLeft].open_gaze = {0, 0, 0, 0};
  e[kRight].open_gaze = {0, 0.7f, 0, 0};
  conjugate_gaze(e, p);
  EXPECT_EQ(e[kLeft].gaze.in, 0.0f);
  EXPECT_EQ(e[kRight].gaze.out, 0.0f);
  // Pointing apart (0.4 left, 0.3 right): ahead.
  e[kLeft].open_gaze = {0, 0.4f, 0, 0};
  e[kRight].open_gaze = {0, 0.3f, 0, 0};
  conjugate_gaze(e, p);
  EXPECT_EQ(across(), 0.0f);
  // Within kGazeDisagree (0.3 left, 0.1 right: 0.4 apart): their mean, 0.1 to the left.
  e[kLeft].open_gaze = {0, 0.3f, 0, 0};
  e[kRight].open_gaze = {0, 0.1f, 0, 0};
  conjugate_gaze(e, p);
  EXPECT_NEAR(across(), 0.1f, 1e-6);
  // The Right eye shut (keep 0): the Left's reading alone.
  e[kLeft].open_gaze = {0, 0.9f, 0, 0};
  e[kRight].open_gaze = {0, 0, 0, 0};
  e[kRight].keep = 0;
  conjugate_gaze(e, p);
  EXPECT_NEAR(across(), 0.9f, 1e-6);
}

TEST(Blink, APhotoReadsItsLidsAgainstThePriors) {
  BlinkCalibrator::Options o;
  o.prior_open = 0.3;
  o.prior_closed = 0.1;
  o.low_edge = 0.25;
  EXPECT_EQ(BlinkCalibrator::from_priors(0.3, o), 0.0);
  EXPECT_EQ(BlinkCalibrator::from_priors(0.35, o), 0.0);  // wider than the prior: open
  EXPECT_EQ(BlinkCalibrator::from_priors(0.1, o), 1.0);
  EXPECT_EQ(BlinkCalibrator::from_priors(0.05, o), 1.0);
  // Half-way is 0.5 of the range, (0.5 - 0.25) / 0.75 after the low edge.
  EXPECT_NEAR(BlinkCalibrator::from_priors(0.2, o), 1.0 / 3.0, 1e-12);
  EXPECT_EQ(BlinkCalibrator::from_priors(0.26, o), 0.0);  // a 20% narrowing is under the low edge
}

// A drawn eye: skin, a white almond between the landmarks, a dark iris.
Image eye_image(const Points68& p, Vec2 left_iris, Vec2 right_iris) {
  Image img(240, 200);
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      uint8_t* c = img.at(x, y);
      c[0] = 200, c[1] = 150, c[2] = 130;
      for (const auto& [side, iris] : {std::pair{kLeft, left_iris}, std::pair{kRight, right_iris}}) {
        const Vec2 a = p[side == kLeft ? 45 : 36], b = p[side == kLeft ? 42 : 39];
        const Vec2 mid = 0.5f * (a + b);
        const float hw = 0.5f * (a - b).norm(), hh = 0.5f * (p[side == kLeft ? 44 : 37] - p[side == kLeft ? 46 : 41]).norm();
        const float ex = (float(x) - mid.x()) / hw, ey = (float(y) - mid.y()) / hh;
        if (ex * ex + ey * ey > 1) continue;
        const bool in_iris = (Vec2(float(x), float(y)) - iris).norm() < 5.5f;
        const uint8_t v = in_iris ? 40 : 235;
        c[0] = c[1] = c[2] = v;
      }
    }
  }
  return img;
}

TEST(Gaze, IrisIsFoundWhereItWasDrawn) {
  const Points68 p = face_with_eyes(0.36, 0.36);
  for (const auto& [l, r] : {std::pair{Vec2(165, 100), Vec2(115, 100)}, std::pair{Vec2(171, 101), Vec2(109, 99)},
                             std::pair{Vec2(160, 99), Vec2(120, 101)}}) {
    const Image img = eye_image(p, l, r);
    const auto fl = locate_iris(img, p, kLeft), fr = locate_iris(img, p, kRight);
    ASSERT_TRUE(fl && fr);
    EXPECT_LT((*fl - l).norm(), 1.0f) << fl->transpose() << " vs " << l.transpose();
    EXPECT_LT((*fr - r).norm(), 1.0f) << fr->transpose() << " vs " << r.transpose();
    // And the geometry reads the drawn offset: 6 px of 30 out is +0.2.
    EXPECT_NEAR(gaze_offset(p, kRight, *fr).horizontal, (115.0 - static_cast<double>(r.x())) / 30.0, 0.035);
  }
  // A shut eye (lids 1 px apart) is not searched.
  EXPECT_FALSE(locate_iris(eye_image(p, {165, 100}, {115, 100}), face_with_eyes(0.36, 0.03), kRight));
}

// The look-down correction lets a lowered lid read as open, but never makes
// a lid wider than the eye's open centre: wide-open frames whose iris sits
// low (as cap13's brows-up frames) must not raise that centre, or the eye
// open as usual afterwards reads as half shut.
TEST(Blink, ALookDownNeverWidensTheOpenCentre) {
  EyeModule eye(kRight, EyeModule::Options{});
  const Points68 usual = face_with_eyes(0.3, 0.3), wide = face_with_eyes(0.36, 0.36);
  const Image centred = eye_image(usual, {165, 100}, {115, 100});
  const Image low = eye_image(wide, {165, 103}, {115, 103});  // a full look down (0.1 eye widths)
  for (int i = 0; i < 60; ++i) EXPECT_EQ(eye.read(centred, usual, {}).blink, 0.0);  // the median: centred
  double wide_blink = 1;
  for (int i = 0; i < 20; ++i) wide_blink = eye.read(low, wide, {}).blink;
  EXPECT_EQ(wide_blink, 0.0);
  // Uncapped, 0.36 / (1 - 0.48) = 0.69 fed the open centre and these read 1.
  for (int i = 0; i < 10; ++i) EXPECT_LT(eye.read(centred, usual, {}).blink, 0.05) << "frame " << i;
  // A real blink still reads.
  const Points68 shut = face_with_eyes(0.3, 0.08);
  EXPECT_GT(eye.read(eye_image(shut, {165, 100}, {115, 100}), shut, {}).blink, 0.9);
}

// On video a look down explains a lowered lid only once it has held
// (down_hold frames): a closing lid covers the iris' top, and the iris finder
// reads a look down on the blink's own frames, which must still read as a
// blink; a look down that holds lowers the lid and reads open again.
TEST(Blink, ALookDownExplainsALowerLidOnlyOnceItHasHeld) {
  const Points68 usual = face_with_eyes(0.3, 0.3), lowered = face_with_eyes(0.2, 0.2);
  const Image centred = eye_image(usual, {165, 100}, {115, 100});
  const Image low = eye_image(lowered, {165, 103}, {115, 103});  // the iris low, the lid at 0.67 of open
  for (int hold : {1, 8}) {
    EyeModule::Options o;
    o.down_hold = hold;
    EyeModule eye(kRight, o);
    for (int i = 0; i < 60; ++i) eye.read(centred, usual, {});
    std::vector<double> blink;
    for (int i = 0; i < 20; ++i) blink.push_back(eye.read(low, lowered, {}).blink);
    if (hold == 1) {
      EXPECT_EQ(blink[0], 0.0) << "taken at once, the look explains the closing lid away";
    } else {
      for (int i = 0; i < 7; ++i) EXPECT_GT(blink[size_t(i)], 0.7) << "frame " << i << " of a blink";
      for (int i = 7; i < 20; ++i) EXPECT_EQ(blink[size_t(i)], 0.0) << "frame " << i << " of a held look down";
    }
  }
}

// The upper lid follows a look down: an iris that reads low in an eye as
// open as usual, or wider (real faces' brow raises: the finder reads lower
// as the lash line leaves its search), is not a look down; in a lid lowered
// as a look lowers it, it is.
TEST(Gaze, AnIrisReadingLowIsALookDownOnlyWhereTheLidFollows) {
  EyeModule eye(kRight, EyeModule::Options{});
  const Points68 usual = face_with_eyes(0.3, 0.3), wide = face_with_eyes(0.36, 0.36),
                 lowered = face_with_eyes(0.2, 0.2);  // 0.67 of open: (1 - 0.67) / 0.48, a 0.69 look down
  for (int i = 0; i < 60; ++i) eye.read(eye_image(usual, {165, 100}, {115, 100}), usual, {});
  const double margin = EyeModule::Options{}.down_margin;
  // The iris a full look down (0.1 eye widths) low.
  EXPECT_LE(eye.read(eye_image(wide, {165, 103}, {115, 103}), wide, {}).gaze.down, margin + 1e-6);
  EXPECT_LE(eye.read(eye_image(usual, {165, 103}, {115, 103}), usual, {}).gaze.down, margin + 0.02) << "the open centre sits a little under 0.3";
  const EyeModule::Reading down = eye.read(eye_image(lowered, {165, 103}, {115, 103}), lowered, {});
  EXPECT_GT(down.gaze.down, 0.6);
  EXPECT_EQ(down.blink, 0.0) << "the look explains the lowered lid";
  // Uncapped, the same iris reads a full look down in the wide eye.
  EyeModule::Options uncapped;
  uncapped.down_margin = 10;
  EyeModule plain(kRight, uncapped);
  for (int i = 0; i < 60; ++i) plain.read(eye_image(usual, {165, 100}, {115, 100}), usual, {});
  EXPECT_GT(plain.read(eye_image(wide, {165, 103}, {115, 103}), wide, {}).gaze.down, 0.8);
}

// Both eyes' lids at `upper` above and `lower` below the corner line, in
// corner distances (face_with_eyes' 30-px eyes).
Points68 face_with_lids(double upper, double lower) {
  Points68 p = face_with_eyes(0.3, 0.3);
  for (const auto& [uo, ui, li, lo] : {std::array{37, 38, 40, 41}, std::array{44, 43, 47, 46}}) {
    p[size_t(uo)].y() = p[size_t(ui)].y() = static_cast<float>(100 - 30 * upper);
    p[size_t(lo)].y() = p[size_t(li)].y() = static_cast<float>(100 + 30 * lower);
  }
  return p;
}

TEST(Lids, HeightsAreEachLidOverTheCornerDistance) {
  const LidHeights h = lid_heights(face_with_lids(0.2, 0.1), kLeft);
  EXPECT_NEAR(h.upper, 0.2, 1e-6);
  EXPECT_NEAR(h.lower, 0.1, 1e-6);
  EXPECT_NEAR(h.upper + h.lower, eye_openness(face_with_lids(0.2, 0.1), kLeft), 1e-6);
}

// A laugh's lower lid rises into the eye with the upper lid up: a squint,
// and the blink reads only what the upper lid does. A blink, whose closing
// lids gather near the lower one, and the lid's small noise are no squint.
TEST(Lids, TheLowerLidRisingIsASquintAndNotABlink) {
  const Image blank(240, 200);
  EyeModule::Options with, without;
  with.iris = without.iris = false;
  without.lids.enabled = false;
  EyeModule eye(kLeft, with), plain(kLeft, without);
  for (int i = 0; i < 60; ++i) {
    const Points68 rest = face_with_lids(0.2, 0.1);
    EXPECT_EQ(eye.read(blank, rest, {}).squint, 0.0) << "frame " << i;
    plain.read(blank, rest, {});
  }
  EXPECT_EQ(eye.read(blank, face_with_lids(0.2, 0.085), {}).squint, 0.0) << "0.015 up: under the dead zone";
  const Points68 laugh = face_with_lids(0.18, 0.045);  // the lower lid 0.055 up, the upper at 0.9 of its rest
  const LidCalibrator::Options q;
  const EyeModule::Reading r = eye.read(blank, laugh, {});
  EXPECT_NEAR(r.squint, (0.055 - q.dead_lower) / (q.full_squint - q.dead_lower), 0.03);
  EXPECT_EQ(r.wide, 0.0);
  EXPECT_LT(r.blink, 0.05) << "the squint explains the narrowed eye";
  EXPECT_GT(plain.read(blank, laugh, {}).blink, 0.15) << "without it the laugh read as a part blink";
  const EyeModule::Reading shut = eye.read(blank, face_with_lids(0.01, 0.03), {});
  EXPECT_EQ(shut.squint, 0.0);
  EXPECT_GT(shut.blink, 0.9);
  EyeModule::Options photo = with;
  photo.photo = true;
  EXPECT_EQ(EyeModule(kLeft, photo).read(blank, laugh, {}).squint, 0.0) << "a photo has no rest to read it against";
}

// A lid's middle sits in front of the corners: as the chin rises the lower
// lid's depth shrinks and the upper lid's height grows. A raised chin alone
// is no squint and no widening.
TEST(Lids, AChinRaisedIsNotASquintOrAWideEye) {
  LidCalibrator eye;
  for (int i = 0; i < 30; ++i) eye.update({0.2, 0.1}, 0, 0);
  const double s = std::sin(15 * std::numbers::pi / 180);
  const LidCalibrator::Options q;
  const LidHeights raised{0.2 + q.pitch_upper * s, 0.1 - q.pitch_lower * s};
  EXPECT_EQ(eye.update(raised, 15, 0).squint, 0.0);
  EXPECT_EQ(eye.update(raised, 15, 0).wide, 0.0);
  EXPECT_GT(eye.update(raised, 0, 0).squint, 0.2) << "the same lids, the head level";
}

// The upper lid rising off the eye is eyeWide, to ICT's 0.082 at 1; a look
// up lifts it as far as the avatar's own look shape does, and is no
// widening.
TEST(Lids, TheUpperLidRisingIsAWideEyeUnlessTheEyeLooksUp) {
  LidCalibrator eye;
  for (int i = 0; i < 30; ++i) eye.update({0.2, 0.1}, 0, 0);
  const LidCalibrator::Options q;
  EXPECT_EQ(eye.update({0.2 + 0.02, 0.1}, 0, 0).wide, 0.0) << "under the dead zone";
  const LidCalibrator::Reading wide = eye.update({0.2 + 0.06, 0.1}, 0, 0);
  EXPECT_NEAR(wide.wide, (0.06 - q.dead_upper) / (q.full_wide - q.dead_upper), 0.015);  // the rest to a 0.001 bin
  EXPECT_EQ(wide.squint, 0.0);
  EXPECT_EQ(eye.update({0.2 + 0.06, 0.1 - 0.02 * 0.6}, 0, 0.6).wide, 0.0) << "a look up 0.6: 0.047 of the rise";
  EXPECT_EQ(eye.update({0.2 + 0.06, 0.1 - 0.02 * 0.6}, 0, 0.6).squint, 0.0);
}

TEST(PostProcess, ZeroesExactlyTheSmallerWeightOfEachUnreasonablePair) {
  const Character& c = test::ict();
  const auto ra = datagen::ReasonableArray::load(FXR_CONFIGS_DIR "/reasonable.yaml", c);
  // Every forbidden pair, one at a time, among other active weights that
  // are allowed with both: only the smaller of the pair becomes 0.
  size_t pairs = 0;
  for (size_t a = 0; a < ra.size(); ++a) {
    for (size_t b = a + 1; b < ra.size(); ++b) {
      if (ra.allowed(a, b)) continue;
      std::vector<float> w(ra.size(), 0.0f);
      w[a] = 0.3f;
      w[b] = 0.7f;
      size_t bystander = ra.size();
      for (size_t k = 0; k < ra.size() && bystander == ra.size(); ++k) {
        if (k != a && k != b && ra.allowed(k, a) && ra.allowed(k, b)) bystander = k;
      }
      if (bystander < ra.size()) w[bystander] = 0.5f;
      std::vector<float> out = w;
      ra.apply(out);
      std::vector<float> expect = w;
      expect[a] = 0.0f;
      ASSERT_EQ(out, expect) << c.targets[a].name << " / " << c.targets[b].name;
      std::swap(w[a], w[b]);
      out = w;
      ra.apply(out);
      expect = w;
      expect[b] = 0.0f;
      ASSERT_EQ(out, expect);
      ++pairs;
    }
  }
  EXPECT_EQ(pairs, ra.forbidden_pairs());
  EXPECT_GT(pairs, 30u);
}

TEST(Ema, StepHasTheAnalyticResponseAndAGapRestartsIt) {
  Ema ema(0.3);
  float x = 0;
  ema.apply({&x, 1});
  EXPECT_EQ(x, 0.0f);
  for (int n = 1; n <= 10; ++n) {
    x = 1;
    ema.apply({&x, 1});
    EXPECT_NEAR(x, 1 - std::pow(0.7, n), 1e-6) << n;
  }
  ema.reset();  // a gap: the next value passes through, not blended with the past
  x = 0.25f;
  ema.apply({&x, 1});
  EXPECT_EQ(x, 0.25f);
  // The same time constant at any frame rate: two frames at 60 fps = one at 30.
  EXPECT_DOUBLE_EQ(ema_alpha_at(0.5, 30), 0.5);
  EXPECT_NEAR(1 - std::pow(1 - ema_alpha_at(0.5, 60), 2), 0.5, 1e-12);
  EXPECT_EQ(ema_alpha_at(1.0, 60), 1.0);
  EXPECT_THROW(Ema(0.0), Error);
}

// A blink's component follows a rise at once and smooths its fall; the
// others smooth both ways.
TEST(Ema, ABlinkRisesAtOnceAndFallsSmoothly) {
  Ema ema(0.3, {1});
  float x[2] = {0, 0};
  ema.apply(x);
  x[0] = x[1] = 1;
  ema.apply(x);
  EXPECT_NEAR(x[0], 0.3f, 1e-6);
  EXPECT_EQ(x[1], 1.0f);
  x[0] = x[1] = 0;
  ema.apply(x);
  EXPECT_NEAR(x[0], 0.21f, 1e-6);
  EXPECT_NEAR(x[1], 0.7f, 1e-6);
}

// While an eye reads shut the brows rise no higher (a frown grows no
// shallower) than their last open-eyed reading, and only the brows; a gap
// forgets it.
TEST(BrowHold, ThroughABlinkBrowsRiseNoHigherThanTheirOpenEyedReading) {
  BrowHold hold({"browOuterUpLeft", "jawOpen", "browDownLeft"});
  std::vector<float> w = {0.5f, 0.4f, 0.2f};
  hold.apply(w, 0.0);
  EXPECT_EQ(w, (std::vector<float>{0.5f, 0.4f, 0.2f}));
  w = {0.7f, 0.5f, 0.1f};
  hold.apply(w, 0.9);  // shut: the lids drag the brows up; the raise keeps 0.5, the frown 0.2
  EXPECT_EQ(w, (std::vector<float>{0.5f, 0.5f, 0.2f}));
  w = {0.1f, 0.5f, 0.6f};
  hold.apply(w, 0.9);  // still shut, the brows coming down: read as they come
  EXPECT_EQ(w, (std::vector<float>{0.1f, 0.5f, 0.6f}));
  w = {0.6f, 0.5f, 0.0f};
  hold.apply(w, 0.9);  // the bound is the last open-eyed reading, not the last shut one
  EXPECT_EQ(w, (std::vector<float>{0.5f, 0.5f, 0.2f}));
  w = {0.3f, 0.5f, 0.3f};
  hold.apply(w, 0.2);  // open again: read as they are, and remembered
  EXPECT_EQ(w, (std::vector<float>{0.3f, 0.5f, 0.3f}));
  hold.reset();
  w = {0.8f, 0.0f, 0.8f};
  hold.apply(w, 1.0);  // shut with nothing remembered: left alone
  EXPECT_EQ(w, (std::vector<float>{0.8f, 0.0f, 0.8f}));
}

TEST(Pipeline, LipGapIsTheInnerLipOpeningOverTheEyeDistance) {
  Points68 p = face_with_eyes(0.3, 0.3);  // outer corners 80 px apart
  for (int i = 61; i <= 63; ++i) p[size_t(i)] = {130.0f + float(i), 150};
  for (int i = 65; i <= 67; ++i) p[size_t(i)] = {130.0f + float(128 - i), 158};
  EXPECT_NEAR(lip_gap(p), 8.0 / 80.0, 1e-6);
}

Track small_track() {
  Track t;
  for (const auto& target : test::ict().targets) t.names.push_back(target.name);
  t.fps = 25;
  for (int i = 0; i < 30; ++i) {
    FrameResult f;
    f.found = i != 1;
    if (f.found) {
      f.weights.assign(t.names.size(), 0.0f);
      f.weights[0] = 0.01f * float(i);
      f.pose = {i == 0 ? 30.0 : 0.0, 5.0, -2.0};
    }
    t.frames.push_back(f);
  }
  return t;
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

TEST(Outputs, CsvHasOneRowPerFrameAndMarksFramesWithoutAFace) {
  const Track t = small_track();
  std::stringstream csv(track_csv(t));
  std::string line;
  std::getline(csv, line);
  const auto header = split(line);
  ASSERT_EQ(header.size(), 2 + t.names.size() + 4);
  EXPECT_EQ(header[0], "frame");
  EXPECT_EQ(header[2], t.names[0]);
  EXPECT_EQ(header.back(), "face_found");
  std::vector<std::vector<std::string>> rows;
  while (std::getline(csv, line)) rows.push_back(split(line));
  ASSERT_EQ(rows.size(), t.frames.size());
  for (const auto& r : rows) ASSERT_EQ(r.size(), header.size());
  EXPECT_EQ(rows[1][1], "0.04000");  // time of frame 1 at 25 fps
  EXPECT_EQ(rows[1].back(), "0");
  for (size_t i = 2; i + 1 < rows[1].size(); ++i) EXPECT_EQ(rows[1][i], "") << i;
  EXPECT_EQ(rows[2][2], "0.0200");
  EXPECT_EQ(rows[0][2 + t.names.size()], "30.00");
  EXPECT_EQ(rows[2].back(), "1");
  size_t marked = 0;
  for (const auto& r : rows) marked += r.back() == "1" ? 1 : 0;
  EXPECT_EQ(frames_with_face(t), marked);
  EXPECT_LT(frames_with_face(t), t.frames.size()) << "frame 1 has no face";
}

TEST(Outputs, PhotoCsvNamesEachFileAndWithEveryFaceItsIndexAndBox) {
  Track t = small_track();
  t.frames.resize(3);
  t.photos = {{"a.jpg", -1}, {"sub/b, c.jpg", -1}, {"d.png", -1}};
  std::stringstream csv(track_csv(t));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line.substr(0, 5 + t.names[0].size()), "file," + t.names[0]);
  std::getline(csv, line);
  EXPECT_EQ(line.substr(0, 6), "a.jpg,");
  std::getline(csv, line);
  EXPECT_EQ(line.substr(0, 15), "\"sub/b, c.jpg\",");  // a comma in a name is quoted
  EXPECT_EQ(line.back(), '0');                          // small_track's frame 1 has no face
  // Every face: face index and box after the file.
  t.all_faces = true;
  t.photos = {{"a.jpg", 0}, {"a.jpg", 1}, {"d.png", -1}};
  t.frames[0].box = {10, 20, 110.5f, 121};
  t.frames[1] = t.frames[0];
  t.frames[1].box.left = 200;
  t.frames[2] = FrameResult{};
  std::stringstream all(track_csv(t));
  std::getline(all, line);
  EXPECT_EQ(line.substr(0, 47), "file,face,box_left,box_top,box_right,box_bottom");
  std::getline(all, line);
  EXPECT_EQ(line.substr(0, 30), "a.jpg,0,10.0,20.0,110.5,121.0,");
  std::getline(all, line);
  EXPECT_EQ(line.substr(0, 14), "a.jpg,1,200.0,");
  std::getline(all, line);
  EXPECT_EQ(line.substr(0, 12), "d.png,,,,,,,");  // no face: no index, no box
  EXPECT_EQ(line.back(), '0');
}

TEST(Vmc, ABadAddressIsOneErrorAndAFrameIsOneOscBundleOnTheWire) {
  const std::vector<std::string> names = small_track().names;
  for (const std::string bad : {"127.0.0.1", "127.0.0.1:", ":39539", "127.0.0.1:0", "127.0.0.1:70000", "h:39539x"}) {
    try {
      VmcSender s(bad, names);
      ADD_FAILURE() << bad << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("--vmc " + bad + ": expected HOST:PORT"), std::string::npos) << e.what();
    }
  }
  // A receiving socket on loopback gets one bundle per frame with a face.
  const int sock = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(sock, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  socklen_t len = sizeof addr;
  ASSERT_EQ(::getsockname(sock, reinterpret_cast<sockaddr*>(&addr), &len), 0);
  timeval tv{2, 0};
  ::setsockopt(sock, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  VmcSender s("127.0.0.1:" + std::to_string(ntohs(addr.sin_port)), names);
  const Track t = small_track();
  s.send(t.frames[1]);  // no face: nothing sent
  s.send(t.frames[2]);
  EXPECT_EQ(s.bundles_sent(), 1u);
  char buf[65536];
  const ssize_t n = ::recv(sock, buf, sizeof buf, 0);
  ::close(sock);
  ASSERT_GT(n, 16);
  EXPECT_EQ(std::string(buf, 8), std::string("#bundle\0", 8));
  // 52 Blend/Val of (string, float), Apply, Bone/Pos (string, 7 floats).
  const std::string wire(buf, static_cast<size_t>(n));
  size_t vals = 0;
  for (size_t at = wire.find("/VMC/Ext/Blend/Val"); at != std::string::npos; at = wire.find("/VMC/Ext/Blend/Val", at + 1)) ++vals;
  EXPECT_EQ(vals, 52u);
  EXPECT_NE(wire.find("/VMC/Ext/Blend/Apply"), std::string::npos);
  EXPECT_NE(wire.find("/VMC/Ext/Bone/Pos"), std::string::npos);
  EXPECT_NE(wire.find("EyeBlinkLeft"), std::string::npos);
}

TEST(Outputs, ArkitMergesSplitShapesInLiveLinkFaceOrder) {
  Track t = small_track();
  const auto& arkit = arkit_names();
  ASSERT_EQ(arkit.size(), 52u);
  EXPECT_EQ(arkit[0], "eyeBlinkLeft");
  EXPECT_EQ(arkit[17], "jawOpen");
  EXPECT_EQ(arkit[43], "browInnerUp");
  EXPECT_EQ(arkit[51], "tongueOut");
  auto at = [&t](const std::string& n) {
    return static_cast<size_t>(std::find(t.names.begin(), t.names.end(), n) - t.names.begin());
  };
  std::vector<float> w(t.names.size(), 0.0f);
  w[at("browInnerUpLeft")] = 0.2f;
  w[at("browInnerUpRight")] = 0.6f;
  w[at("cheekPuffLeft")] = 0.5f;
  w[at("jawOpen")] = 0.7f;
  w[at("mouthSmileRight")] = 0.3f;
  const std::vector<float> a = to_arkit(t.names, w);
  EXPECT_FLOAT_EQ(a[43], 0.4f);
  EXPECT_FLOAT_EQ(a[46], 0.25f);  // cheekPuff
  EXPECT_FLOAT_EQ(a[17], 0.7f);
  EXPECT_FLOAT_EQ(a[24], 0.3f);  // mouthSmileRight
  EXPECT_FLOAT_EQ(a[51], 0.0f);
  float rest = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    if (i != 43 && i != 46 && i != 17 && i != 24) rest += a[i];
  }
  EXPECT_EQ(rest, 0.0f);

  std::stringstream csv(track_arkit_csv(t));
  std::string line;
  std::getline(csv, line);
  const auto header = split(line);
  ASSERT_EQ(header.size(), 2u + 52u + 9u);
  EXPECT_EQ(header[0], "Timecode");
  EXPECT_EQ(header[1], "BlendShapeCount");
  EXPECT_EQ(header[2], "EyeBlinkLeft");
  EXPECT_EQ(header[53], "TongueOut");
  EXPECT_EQ(header[54], "HeadYaw");
  std::vector<std::vector<std::string>> rows;
  while (std::getline(csv, line)) rows.push_back(split(line));
  ASSERT_EQ(rows.size(), t.frames.size());
  EXPECT_EQ(rows[0][0], "00:00:00:00.000");
  EXPECT_EQ(rows[26][0], "00:00:01:01.000");
  EXPECT_EQ(rows[0][1], "61");
  EXPECT_NEAR(std::stod(rows[0][54]), 30.0 * std::numbers::pi / 180.0, 1e-4);  // HeadYaw, radians
  EXPECT_EQ(rows[1][1], "0");
  EXPECT_EQ(rows[1].size(), header.size());
}

// The .glb carries the character and the animation as glTF viewers read it.
TEST(Outputs, GlbHasTheMorphWeightAndHeadRotationAnimation) {
  const Track t = small_track();
  const std::string glb = track_glb(t, test::ict());
  tinygltf::Model m;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromMemory(&m, &err, &warn, reinterpret_cast<const unsigned char*>(glb.data()),
                                          static_cast<unsigned>(glb.size())))
      << err;
  ASSERT_EQ(m.animations.size(), 1u);
  const auto& anim = m.animations[0];
  ASSERT_EQ(anim.channels.size(), 2u);
  EXPECT_EQ(anim.channels[0].target_path, "weights");
  EXPECT_EQ(anim.channels[1].target_path, "rotation");
  const size_t keys = t.frames.size() - 1;  // frame 1 had no face: no key
  const auto& times = m.accessors[size_t(anim.samplers[0].input)];
  EXPECT_EQ(times.count, keys);
  EXPECT_NEAR(times.maxValues[0], 29.0 / 25.0, 1e-6);
  const auto& weights = m.accessors[size_t(anim.samplers[0].output)];
  EXPECT_EQ(weights.count, keys * test::ict().targets.size());
  // Key 1 is frame 2: target 0 at 0.02.
  const auto& wv = m.bufferViews[size_t(weights.bufferView)];
  const auto* w = reinterpret_cast<const float*>(m.buffers[0].data.data() + wv.byteOffset + weights.byteOffset);
  EXPECT_FLOAT_EQ(w[test::ict().targets.size()], 0.02f);
  // Key 0: yaw 30, pitch 5, roll -2 as a quaternion about the head pivot.
  const auto& rot = m.accessors[size_t(anim.samplers[1].output)];
  const auto& rv = m.bufferViews[size_t(rot.bufferView)];
  const auto* q = reinterpret_cast<const float*>(m.buffers[0].data.data() + rv.byteOffset + rot.byteOffset);
  const Eigen::Quaternionf expect(render::pose_rotation({30, 5, -2}).cast<float>());
  EXPECT_NEAR(std::abs(Eigen::Quaternionf(q[3], q[0], q[1], q[2]).dot(expect)), 1.0f, 1e-6f);
  EXPECT_EQ(m.nodes[size_t(anim.channels[1].target_node)].name, "head_pivot");
  // The lashes blend as strands, their cover in COLOR_0's alpha (dense at the
  // lid, sparse at the tips); everything else is opaque. The character file
  // keeps RGB colours (its bytes name it in datasets and runs).
  const Character& c = test::ict();
  const Appearance looks = compute_appearance(c);
  const std::vector<float> cover = lash_cover(c, looks);
  size_t blended_lashes = 0;
  for (const auto& prim : m.meshes[0].primitives) {
    const auto& mat = m.materials[size_t(prim.material)];
    const auto& col = m.accessors[size_t(prim.attributes.at("COLOR_0"))];
    ASSERT_EQ(col.type, TINYGLTF_TYPE_VEC4);
    if (mat.name.starts_with("eyelashes")) {
      EXPECT_EQ(mat.alphaMode, "BLEND");
      ++blended_lashes;
    }
  }
  EXPECT_EQ(blended_lashes, 2u);
  const auto& col = m.accessors[size_t(m.meshes[0].primitives[0].attributes.at("COLOR_0"))];
  const auto& cv = m.bufferViews[size_t(col.bufferView)];
  const auto* rgba = reinterpret_cast<const float*>(m.buffers[0].data.data() + cv.byteOffset + col.byteOffset);
  ASSERT_EQ(col.count, c.vertex_count());
  float lash_min = 1, lash_max = 0;
  for (size_t v = 0; v < c.vertex_count(); ++v) {
    EXPECT_FLOAT_EQ(rgba[4 * v + 3], cover[v]);
    if (looks.material[v] != Material::Lashes) continue;
    lash_min = std::min(lash_min, rgba[4 * v + 3]);
    lash_max = std::max(lash_max, rgba[4 * v + 3]);
  }
  EXPECT_GT(lash_min, 0.0f);
  EXPECT_LT(lash_max, 0.97f);  // the densest, at an upper lid's root, over its stacked strips
  EXPECT_LT(lash_min, 0.1f);   // the tips
  tinygltf::Model file;
  const std::string plain = character_to_glb(c);
  ASSERT_TRUE(loader.LoadBinaryFromMemory(&file, &err, &warn, reinterpret_cast<const unsigned char*>(plain.data()),
                                          static_cast<unsigned>(plain.size())))
      << err;
  EXPECT_EQ(file.accessors[size_t(file.meshes[0].primitives[0].attributes.at("COLOR_0"))].type, TINYGLTF_TYPE_VEC3);
  // Still a character file fxr reads (identity modes left out).
  const std::filesystem::path f = test::tmp_dir() / "track.glb";
  {
    std::ofstream(f, std::ios::binary) << glb;
  }
  const Character back = load_character(f);
  EXPECT_EQ(back.targets.size(), test::ict().targets.size());
  EXPECT_TRUE(back.identity_modes.empty());
}

}  // namespace
}  // namespace fxr::retarget

namespace fxr::retarget {
namespace {

// The actor's neutral is the median of the rest frames' aligned landmarks:
// frames with the mouth open are not rest frames, and too few rest frames
// give no calibration.
TEST(Calibration, ActorNeutralIsTheMedianOfTheRestFrames) {
  const face::AlignmentTemplate tmpl = face::make_template(test::ict());
  Track t;
  t.names = {"jawOpen"};
  auto frame = [&](float scale, Vec2 shift, float jitter, bool open) {
    FrameResult f;
    f.found = true;
    f.weights = {0.0f};
    for (size_t j = 0; j < kNumLandmarks; ++j) {
      Vec2 p = tmpl.points[j];
      if (open && j >= 56 && j <= 58) p.y() += 12;  // lower lip down
      if (open && j >= 65 && j <= 67) p.y() += 12;
      if (j < 60) p.x() += jitter * static_cast<float>(static_cast<int>(j * 7 % 5) - 2);  // inner lips stay closed
      f.landmarks[j] = scale * p + shift;  // the image: the template scaled and moved
    }
    return f;
  };
  for (int i = 0; i < 9; ++i) t.frames.push_back(frame(2.0f + 0.1f * float(i), Vec2(40, 30), 0.0f, false));
  EXPECT_FALSE(actor_neutral(t, tmpl).has_value());  // 9 rest frames: too few
  t.frames.push_back(frame(2.5f, Vec2(10, 20), 0.2f, false));  // one jittered rest frame
  t.frames.push_back(frame(2.5f, Vec2(10, 20), 0.2f, false));
  for (int i = 0; i < 5; ++i) t.frames.push_back(frame(2.2f, Vec2(0, 0), 0.0f, true));  // talking
  EXPECT_EQ(summarise(t).rest_frames, 11u);
  const auto n = actor_neutral(t, tmpl);
  ASSERT_TRUE(n.has_value());
  double worst = 0;
  for (size_t j = 0; j < kNumLandmarks; ++j) worst = std::max(worst, static_cast<double>(((*n)[j] - tmpl.points[j]).norm()));
  EXPECT_LT(worst, 1e-3);  // the median ignores the open mouths and the jitter
}

// A found face: the template at twice its size, moved into the image, with
// these weights (the track-figure tests move its points from there).
FrameResult template_face(const face::AlignmentTemplate& tmpl, std::vector<float> weights) {
  FrameResult f;
  f.found = true;
  f.weights = std::move(weights);
  for (size_t j = 0; j < kNumLandmarks; ++j) f.landmarks[j] = 2.0f * tmpl.points[j] + Vec2(30, 20);
  return f;
}

// The track figures on a face whose lips part and widen by known amounts and
// whose weights follow them: r = 1 where a weight tracks its signal, NaN for
// targets the model lacks, the smile percentile from the wide frames only,
// and the chart has one panel per charted group.
TEST(TrackFigures, FollowTheFaceAnalyticallyAndChartEachGroup) {
  const face::AlignmentTemplate tmpl = face::make_template(test::ict());
  Track t;
  t.names = {"jawOpen", "mouthSmileLeft", "mouthSmileRight"};
  auto frame = [&](float gap, float widen) {
    FrameResult f = template_face(tmpl, {gap / 10.0f, widen / 6.0f, widen / 6.0f});
    for (size_t j = 65; j <= 67; ++j) f.landmarks[j].y() += gap;  // the inner lower lip drops
    f.landmarks[48].x() -= widen;                                  // the mouth corners move apart
    f.landmarks[54].x() += widen;
    return f;
  };
  for (int i = 0; i < 12; ++i) t.frames.push_back(frame(0, 0));  // rest
  const float gaps[] = {4, 6, 8, 10}, widens[] = {1, 2, 6};
  for (int i = 0; i < 24; ++i) t.frames.push_back(frame(gaps[i % 4], widens[i % 3]));
  t.frames.emplace_back();  // a frame without a face is skipped
  const TrackSummary s = summarise(t);
  EXPECT_EQ(s.with_face, 36u);
  EXPECT_EQ(s.rest_frames, 12u);
  EXPECT_GT(s.jaw_lip_r, 0.99);
  EXPECT_GT(s.smile_width_r, 0.999);
  EXPECT_TRUE(std::isnan(s.brow_height_r));  // no brow targets in this model
  EXPECT_TRUE(std::isnan(s.blink_lid_r));
  EXPECT_EQ(s.wide_frames, 8u);              // only the 6-px widening is >= 8% of the mouth
  EXPECT_FLOAT_EQ(static_cast<float>(s.smile_p95_wide), 1.0f);
  EXPECT_NEAR(s.rest_top5, 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(s.rest_blink));  // no blink targets
  const Image chart = track_chart(t, "test");
  EXPECT_EQ(chart.width, 1000);
  EXPECT_EQ(chart.height, 36 + 2 * (300 + 30));  // jaw and smile panels, each with its caption
  t.names = {"cheekPuff", "noseSneerLeft", "noseSneerRight"};
  EXPECT_THROW(track_chart(t, "test"), Error);  // none of the charted targets
  // Eyes half shut on every rest frame (0.2 and 0.4) read 0.3 at rest; the
  // top-5 leaves the eye targets out.
  t.names = {"jawOpen", "eyeBlinkLeft", "eyeBlinkRight"};
  for (FrameResult& f : t.frames) {
    if (f.found) f.weights = {f.weights[0], 0.2f, 0.4f};
  }
  const TrackSummary eyes = summarise(t);
  EXPECT_NEAR(eyes.rest_blink, 0.3, 1e-6);
  EXPECT_NEAR(eyes.rest_top5, 0.0, 1e-12);
  EXPECT_EQ(eyes.blinks, 0u);  // the lids never move
  EXPECT_TRUE(std::isnan(eyes.blink_peak));
}

// The actor's blinks: runs of frames whose lids close under 0.75 of their
// rest opening, each scored by the largest eyeBlink from a frame before it to
// two after; a lid lowered to 0.8 is no blink, and a reading three frames
// after a run is not its.
TEST(TrackFigures, BlinkPeaksAreTheLargestBlinkReadAtEachOfTheActorsBlinks) {
  const face::AlignmentTemplate tmpl = face::make_template(test::ict());
  Track t;
  t.names = {"jawOpen", "eyeBlinkLeft", "eyeBlinkRight"};
  auto frame = [&](float lids, float blink) {
    FrameResult f = template_face(tmpl, {0.0f, blink, blink});
    for (const auto& [corner_a, corner_b, lids_first] : {std::tuple{36, 39, 37}, std::tuple{42, 45, 43}}) {
      const float mid = 0.5f * (f.landmarks[size_t(corner_a)].y() + f.landmarks[size_t(corner_b)].y());
      for (int j : {lids_first, lids_first + 1, lids_first + 3, lids_first + 4}) {
        float& y = f.landmarks[size_t(j)].y();
        y = mid + lids * (y - mid);
      }
    }
    return f;
  };
  for (int i = 0; i < 30; ++i) t.frames.push_back(frame(1.0f, 0.0f));
  t.frames[5] = frame(0.5f, 0.7f);  // first blink: 0.7
  t.frames[10] = frame(0.3f, 0.2f);
  t.frames[11] = frame(0.3f, 0.9f);  // second: 0.9
  t.frames[20] = frame(0.6f, 0.1f);
  t.frames[22] = frame(1.0f, 0.5f);  // two frames after the third: 0.5
  t.frames[23] = frame(1.0f, 0.95f);  // three after: not the blink's
  for (int i = 25; i < 28; ++i) t.frames[size_t(i)] = frame(0.8f, 0.3f);  // lowered, not shut
  const TrackSummary s = summarise(t);
  EXPECT_EQ(s.blinks, 3u);
  EXPECT_NEAR(s.blink_peak, 0.7, 1e-6);  // the median of 0.7, 0.9 and 0.5

  // The brows: raised (their points 2 px up, the weights 0.5) on six
  // open-eyed frames; on a blink's shut frames dlib's brow points rise too
  // while the brow weights stay 0. The brows' r counts the open frames only,
  // so it reads the raise alone.
  t.names = {"browInnerUpLeft", "browInnerUpRight", "browOuterUpLeft", "browOuterUpRight", "eyeBlinkLeft", "eyeBlinkRight"};
  auto brow_frame = [&](float lids, float raise, float weight) {
    FrameResult f = frame(lids, 0.0f);
    f.weights = {weight, weight, weight, weight, 0.0f, 0.0f};
    for (size_t j = 17; j <= 26; ++j) f.landmarks[j].y() -= raise;
    return f;
  };
  t.frames.assign(40, brow_frame(1.0f, 0.0f, 0.0f));
  for (int i = 10; i < 16; ++i) t.frames[size_t(i)] = brow_frame(1.0f, 2.0f, 0.5f);
  for (int i = 25; i < 28; ++i) t.frames[size_t(i)] = brow_frame(0.3f, 2.0f, 0.0f);
  const TrackSummary b = summarise(t);
  EXPECT_NEAR(b.brow_height_r, 1.0, 1e-6);
}

// The landmark similarity's two readings, on a video whose face differs from
// the character's by a fixed offset per point (its identity) and moves away
// from rest on some frames: a method that renders the character's own rest
// at rest and the motion on top scores the offset alone, and 0 once the
// neutral face's rest frames take it off; a method that copies the video
// (identity read as expression) scores 0, then the offset.
TEST(Similarity, TheIdentityOffsetIsTheNeutralFacesMeanAtRest) {
  std::vector<Vec2> identity(kNumLandmarks);
  for (size_t j = 0; j < kNumLandmarks; ++j) identity[j] = Vec2(0.5f * static_cast<float>(j % 3), -2.0f);
  std::vector<ScoredFrame> frames;
  double offset_sq = 0;
  for (const Vec2& o : identity) offset_sq += static_cast<double>(o.squaredNorm()) / kNumLandmarks;
  for (int i = 0; i < 10; ++i) {
    ScoredFrame f;
    f.rest = i < 4;
    const float move = f.rest ? 0.0f : static_cast<float>(i);  // the lips drop on the moving frames
    Points68 character_rest, follows, copies;
    for (size_t j = 0; j < kNumLandmarks; ++j) {
      f.real[j] = Vec2(static_cast<float>(j), static_cast<float>(2 * j));
      if (j >= 48) f.real[j].y() += move;
      character_rest[j] = f.real[j] + identity[j];
      if (j >= 48) character_rest[j].y() -= move;  // the neutral face stays at rest
      follows[j] = f.real[j] + identity[j];
      copies[j] = f.real[j];
    }
    f.rendered = {follows, character_rest, copies};
    frames.push_back(f);
  }
  const std::vector<std::vector<int>> groups{{48, 49, 50}, {0, 1}};
  const std::vector<MethodSimilarity> m = score_similarity(frames, 3, groups, 1);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_NEAR(m[0].all, offset_sq, 1e-9);
  EXPECT_NEAR(m[0].identity_free_all, 0.0, 1e-9);
  EXPECT_NEAR(m[2].all, 0.0, 1e-9);
  EXPECT_NEAR(m[2].identity_free_all, offset_sq, 1e-9);
  // The neutral face: the motion of the six moving frames (4..9 px on the
  // mouth's 20 points), on top of the offset or without it.
  double motion = 0;
  for (int i = 4; i < 10; ++i) motion += i * i * 20.0 / kNumLandmarks / 10.0;
  EXPECT_NEAR(m[1].identity_free_all, motion, 1e-6);
  // Per group: the mouth's points 48-50 (x offsets 0, 0.5, 1), the jaw's 0-1 still.
  ASSERT_EQ(m[1].identity_free_per_region.size(), 2u);
  EXPECT_NEAR(m[1].identity_free_per_region[1], 0.0, 1e-9);
  EXPECT_NEAR(m[0].per_region[0], (4 + 4.25 + 5) / 3.0, 1e-6);
  EXPECT_NEAR(m[0].per_region[1], (4 + 4.25) / 2.0, 1e-6);
  // Without rest frames there is no offset to take off.
  for (auto& f : frames) f.rest = false;
  EXPECT_TRUE(std::isnan(score_similarity(frames, 3, groups, 1)[0].identity_free_all));
  EXPECT_THROW(score_similarity(frames, 3, groups, 3), Error);
  frames[0].rendered.pop_back();
  EXPECT_THROW(score_similarity(frames, 3, groups, 1), Error);
}

}  // namespace
}  // namespace fxr::retarget
