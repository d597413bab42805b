// The face stage: similarity alignment, head pose by PnP, and dlib on renders.
#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include "core/error.hpp"
#include "core/random.hpp"
#include "face/align.hpp"
#include "face/crops.hpp"
#include "face/detector.hpp"
#include "face/head_pose.hpp"
#include "render/face_renderer.hpp"
#include "test_util.hpp"

namespace fxr::face {
namespace {

// An image whose grey level is x + 2y (mod 256 kept away: small images).
Image ramp(int w, int h) {
  Image img(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      uint8_t* c = img.at(x, y);
      c[0] = c[1] = c[2] = static_cast<uint8_t>(std::min(255, x + 2 * y));
    }
  }
  return img;
}

TEST(Crops, ACropSamplesTheImageThroughTheInverseAlignment) {
  // Template = image / 2 (scale 0.5): a region centred at template (20, 10)
  // of side 16 is the image square centred at (40, 20) of side 32.
  const Image img = ramp(100, 60);
  Similarity s;
  s.scale = 0.5;
  CropRegion r{Vec2(20, 10), 16, false};
  std::vector<uint8_t> crop(16 * 16);
  cut_crop(img, s, r, 16, crop.data());
  for (int v = 0; v < 16; ++v) {
    for (int u = 0; u < 16; ++u) {
      // Crop pixel (u, v) averages 2x2 samples about image point (25 + 2u, 5 + 2v).
      const double x = 25 + 2 * u, y = 5 + 2 * v;
      ASSERT_NEAR(crop[size_t(v * 16 + u)], x + 2 * y, 0.51) << u << "," << v;
    }
  }
  // Mirrored: the same square read right to left.
  std::vector<uint8_t> mirrored(16 * 16);
  r.mirror = true;
  cut_crop(img, s, r, 16, mirrored.data());
  for (int v = 0; v < 16; ++v) {
    for (int u = 0; u < 16; ++u) ASSERT_NEAR(mirrored[size_t(v * 16 + u)], crop[size_t(v * 16 + 15 - u)], 1);
  }
}

TEST(Crops, AFaceAtTheBorderIsPaddedWithTheEdgeNeverReadOutside) {
  // A region half off every side of a 20x20 image: the pixels off it read
  // the nearest edge pixel (ASan would catch a read past the buffer).
  const Image img = ramp(20, 20);
  std::vector<uint8_t> crop(32 * 32);
  cut_crop(img, Similarity{}, CropRegion{Vec2(10, 10), 60, false}, 32, crop.data());
  EXPECT_EQ(crop[0], 0) << "top left: pixel (0,0)";
  EXPECT_EQ(crop[31], 19) << "top right: pixel (19,0)";
  EXPECT_EQ(crop[31 * 32], 38) << "bottom left: pixel (0,19)";
  EXPECT_EQ(crop[32 * 32 - 1], 57) << "bottom right: pixel (19,19)";
}

TEST(Crops, ACropIsTheMeanOfItsSamplesAsGreyAtReadsThem) {
  // cut_crop converts each pixel's luma once; the crop must still be the
  // rounded mean of grey_at at each sample (rotated, scaled, mirrored, off
  // the image's edge), on a noise image where any misread pixel shows.
  Image img(90, 70);
  Rng rng(7);
  for (uint8_t& c : img.rgb) c = static_cast<uint8_t>(rng.next_u64() & 0xff);
  Similarity s;
  s.scale = 0.37;
  const double a = 0.3;
  s.rotation << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  s.translation = Eigen::Vector2d(-3, 4);
  for (const bool mirror : {false, true}) {
    const CropRegion r{Vec2(9, 14), 19, mirror};
    constexpr int kSize = 12;
    std::vector<uint8_t> crop(kSize * kSize);
    cut_crop(img, s, r, kSize, crop.data());
    const Eigen::Matrix2d back = s.rotation.transpose() / s.scale;
    const double step = 19.0 / kSize;
    const int n = static_cast<int>(std::ceil(step / s.scale));
    ASSERT_EQ(n, 5);
    for (int v = 0; v < kSize; ++v) {
      for (int u = 0; u < kSize; ++u) {
        float sum = 0;
        for (int j = 0; j < n; ++j) {
          for (int i = 0; i < n; ++i) {
            const double du = (u + (i + 0.5) / n) * step - 9.5, dv = (v + (j + 0.5) / n) * step - 9.5;
            const Eigen::Vector2d x = back * (Eigen::Vector2d(9 + (mirror ? -du : du), 14 + dv) - s.translation);
            sum += grey_at(img, static_cast<float>(x.x()), static_cast<float>(x.y()));
          }
        }
        ASSERT_EQ(crop[size_t(v * kSize + u)], std::clamp(std::lround(sum / float(n * n)), 0L, 255L))
            << u << "," << v << (mirror ? " mirrored" : "");
      }
    }
  }
}

TEST(Crops, StandardisedCropsHaveZeroMeanAndUnitDeviation) {
  std::vector<uint8_t> c(100);
  for (size_t i = 0; i < c.size(); ++i) c[i] = static_cast<uint8_t>(50 + (i * 37) % 101);
  std::vector<float> x(100);
  standardise_crop(c.data(), c.size(), x.data());
  double m = 0, sq = 0;
  for (float v : x) m += double(v) / 100;
  for (float v : x) sq += (double(v) - m) * (double(v) - m) / 100;
  EXPECT_NEAR(m, 0, 1e-5);
  EXPECT_NEAR(sq, 1, 1e-4);
  // A flat crop is zeros, not NaN.
  std::fill(c.begin(), c.end(), uint8_t{77});
  standardise_crop(c.data(), c.size(), x.data());
  for (float v : x) ASSERT_EQ(v, 0.0f);
}

TEST(Crops, ListsParseAndUnknownKindsAreNamed) {
  EXPECT_EQ(parse_crop_list("eyes,nose"), (std::vector<CropKind>{CropKind::EyeRight, CropKind::EyeLeft, CropKind::Nose}));
  EXPECT_EQ(parse_crop_list("nose,cheeks,nose"), (std::vector<CropKind>{CropKind::Nose, CropKind::CheekRight, CropKind::CheekLeft}));
  EXPECT_TRUE(parse_crop_list("none").empty());
  EXPECT_NE(test::error_of([] { parse_crop_list("cheeks,ears"); }).find("'ears'"), std::string::npos);
}

TEST(Crops, RegionsSitOnTheirFeaturesAndTheMirroredOnesOnTheAxis) {
  const AlignmentTemplate t = make_template(test::ict());
  const float axis = 0.5f * (t.points[36].x() + t.points[45].x());
  const CropRegion nose = crop_region(CropKind::Nose, t);
  EXPECT_NEAR(nose.centre.x(), axis, 0.05f);
  EXPECT_GT(nose.centre.y(), t.points[27].y()) << "below the bridge's top";
  EXPECT_LT(nose.centre.y(), t.points[51].y()) << "above the upper lip";
  for (auto [r, l] : {std::pair{CropKind::EyeRight, CropKind::EyeLeft}, {CropKind::CheekRight, CropKind::CheekLeft}}) {
    const CropRegion right = crop_region(r, t), left = crop_region(l, t);
    EXPECT_FALSE(right.mirror);
    EXPECT_TRUE(left.mirror);
    EXPECT_NEAR(right.centre.x() + left.centre.x(), 2 * axis, 0.05f) << "the sides' regions mirror each other";
    EXPECT_NEAR(right.centre.y(), left.centre.y(), 0.05f);
    EXPECT_NEAR(right.side, left.side, 0.01f);  // ICT is symmetric to ~0.1 mm
  }
  // The right cheek (iBUG 0-8's side, the image's left) between the jaw line and the nostril.
  const CropRegion cheek = crop_region(CropKind::CheekRight, t);
  EXPECT_GT(cheek.centre.x(), t.points[2].x());
  EXPECT_LT(cheek.centre.x(), t.points[31].x());
}

TEST(Align, RecoversAKnownSimilarityTo1e5) {
  Rng r(9);
  Points68 from{}, to{};
  const double s = 1.7, th = 23 * std::numbers::pi / 180;
  Eigen::Matrix2d rot;
  rot << std::cos(th), -std::sin(th), std::sin(th), std::cos(th);
  const Eigen::Vector2d t(5, -3);
  for (size_t i = 0; i < 68; ++i) {
    from[i] = Vec2(static_cast<float>(r.uniform(0, 100)), static_cast<float>(r.uniform(0, 100)));
    to[i] = (s * rot * from[i].cast<double>() + t).cast<float>();
  }
  const Similarity fit = fit_similarity(from, to);
  EXPECT_NEAR(fit.scale, s, 1e-5);
  EXPECT_NEAR((fit.rotation - rot).norm(), 0, 1e-5);
  EXPECT_NEAR((fit.translation - t).norm(), 0, 1e-4);
  for (size_t i = 0; i < 68; ++i) EXPECT_LT((fit.apply(from[i]) - to[i]).norm(), 1e-3f);
  // Mirrored targets still give a proper rotation (no reflection).
  for (auto& p : to) p.x() = -p.x();
  EXPECT_NEAR(fit_similarity(from, to).rotation.determinant(), 1.0, 1e-9);
  Points68 same;
  same.fill(Vec2(3, 4));
  EXPECT_THROW(fit_similarity(same, same), Error);
}

TEST(Align, TemplateFitsTheFrameAndAligningItIsTheIdentity) {
  const Character& c = test::ict();
  const AlignmentTemplate t = make_template(c, 128, 0.1);
  float lo = 1e9f, hi = -1e9f;
  for (const auto& p : t.points) {
    lo = std::min({lo, p.x(), p.y()});
    hi = std::max({hi, p.x(), p.y()});
  }
  EXPECT_NEAR(lo, 12.8f - 0.5f, 0.6f);
  EXPECT_NEAR(hi, 128 - 12.8f - 0.5f, 0.6f);
  EXPECT_LT(t.points[30].y(), t.points[8].y()) << "nose above chin: image y points down";
  EXPECT_LT(t.points[36].x(), t.points[45].x()) << "subject's right eye on the image left";
  // A scaled, rotated, shifted copy aligns back onto the template.
  Points68 moved{};
  for (size_t i = 0; i < 68; ++i) {
    moved[i] = Vec2(3.0f * t.points[i].y() + 40, -3.0f * t.points[i].x() + 300);
  }
  const Points68 back = align(moved, t);
  for (size_t i = 0; i < 68; ++i) EXPECT_LT((back[i] - t.points[i]).norm(), 1e-3f) << i;
}

TEST(HeadPose, PnpRecoversTheRenderedPose) {
  const Character& c = test::ict();
  render::RenderConfig cfg;
  render::FaceRenderer r(c, cfg);
  r.pose_mesh({});
  for (const render::Pose want : {render::Pose{0, 0, 0}, render::Pose{25, -10, 5}, render::Pose{-35, 15, -8}}) {
    const render::Camera cam = r.camera(want);
    Points68 pts{};
    for (size_t i = 0; i < 68; ++i) {  // the exact ICT vertices, not jaw substitutes
      pts[i] = cam.project(c.neutral[c.landmarks[i]].cast<double>()).cast<float>();
    }
    const auto got = estimate_pose(pts, vertex_landmarks(c), {cam.focal(), cam.cx(), cam.cy()});
    ASSERT_TRUE(got);
    EXPECT_NEAR(got->yaw_deg, want.yaw_deg, 0.05);
    EXPECT_NEAR(got->pitch_deg, want.pitch_deg, 0.05);
    EXPECT_NEAR(got->roll_deg, want.roll_deg, 0.05);
  }
  const auto p = pose_from_rotation(render::pose_rotation({12, -7, 3}));
  EXPECT_NEAR(p.yaw_deg, 12, 1e-9);
  EXPECT_NEAR(p.pitch_deg, -7, 1e-9);
  EXPECT_NEAR(p.roll_deg, 3, 1e-9);
}

// Renders as datagen makes them: 256 px, random light, skin and background.
render::RenderConfig randomized_256() {
  render::RenderConfig cfg;
  cfg.width = cfg.height = 256;
  cfg.randomize.enabled = true;
  return cfg;
}

TEST(Dlib, FindsTheFaceAnd68PointsOnRendersOfTheIctHead) {
  const Character& c = test::ict();
  render::FaceRenderer r(c, randomized_256());
  const FaceDetector det;
  const LandmarkPredictor pred;
  Rng rng(2024);
  int found = 0;
  double err = 0, iod = 0;
  const int n = 200;
  for (int i = 0; i < n; ++i) {
    Weights w;
    const int k = 1 + static_cast<int>(rng.uniform() * 4);
    for (int j = 0; j < k; ++j) {
      w.emplace_back(static_cast<size_t>(rng.uniform() * double(c.targets.size())), static_cast<float>(rng.uniform(0.1, 1)));
    }
    const render::Pose pose{rng.uniform(-30, 30), rng.uniform(-15, 15), rng.uniform(-10, 10)};
    const render::Frame f = r.render(w, pose, static_cast<uint64_t>(i));
    const auto box = det.detect(f.image);
    if (!box) continue;
    ++found;
    const Points68 pts = pred.predict(f.image, *box);
    double e = 0;
    for (size_t j = 0; j < 68; ++j) e += double((pts[j] - f.landmarks.points[j]).norm());
    err += e / 68;
    iod += double((f.landmarks.points[45] - f.landmarks.points[36]).norm());
  }
  const double mean_err = err / found, mean_iod = iod / found;
  std::printf("dlib on renders: %d/%d faces, mean detector-vs-projected error %.2f px = %.1f%% of the eye-corner distance\n",
              found, n, mean_err, 100 * mean_err / mean_iod);
  EXPECT_GE(found, 190) << ">= 95% of random renders at |yaw| <= 30";
  EXPECT_LT(mean_err / mean_iod, 0.1) << "detector and projected landmarks must agree";
}

// fxr runs dlib's shape-predictor cascade itself to keep the fractions of a
// pixel that dlib's full_object_detection rounds away: rounded as dlib
// rounds (floor(x + 0.5)), the points are dlib's own, on every render.
TEST(Dlib, SubpixelLandmarksRoundToDlibsOwn) {
  const Character& c = test::ict();
  render::FaceRenderer r(c, randomized_256());
  const FaceDetector det;
  const LandmarkPredictor pred;
  dlib::shape_predictor sp;
  dlib::deserialize(kDefaultPredictor) >> sp;
  Rng rng(7);
  int compared = 0, fractional = 0;
  for (int i = 0; i < 20; ++i) {
    const render::Pose pose{rng.uniform(-25, 25), rng.uniform(-10, 10), rng.uniform(-8, 8)};
    const render::Frame f = r.render({{static_cast<size_t>(rng.uniform() * 53.0), 0.8f}}, pose, static_cast<uint64_t>(i));
    const auto box = det.detect(f.image);
    if (!box) continue;
    const Points68 ours = pred.predict(f.image, *box);
    dlib::array2d<dlib::rgb_pixel> img(f.image.height, f.image.width);
    for (int y = 0; y < f.image.height; ++y)
      for (int x = 0; x < f.image.width; ++x) {
        const uint8_t* px = &f.image.rgb[static_cast<size_t>(3 * (y * f.image.width + x))];
        img[y][x] = dlib::rgb_pixel(px[0], px[1], px[2]);
      }
    const dlib::rectangle rect(std::lround(box->left), std::lround(box->top), std::lround(box->right),
                               std::lround(box->bottom));
    const dlib::full_object_detection theirs = sp(img, rect);
    for (unsigned j = 0; j < 68; ++j) {
      EXPECT_EQ(static_cast<long>(std::floor(ours[j].x() + 0.5f)), theirs.part(j).x()) << "frame " << i << " point " << j;
      EXPECT_EQ(static_cast<long>(std::floor(ours[j].y() + 0.5f)), theirs.part(j).y()) << "frame " << i << " point " << j;
      fractional += std::abs(ours[j].x() - std::round(ours[j].x())) > 0.01f;
    }
    ++compared;
  }
  EXPECT_GE(compared, 18);
  EXPECT_GT(fractional, 68 * compared / 2) << "the points keep their fractions";
}

TEST(Dlib, TheEmbeddedFaceDetectorIsDlibsOwn) {
  // fxr reads dlib's detector from its build-time serialisation
  // (face/embed_detector.cpp): the same boxes and scores as dlib's own,
  // decoded from its compressed string, on faces turned every way.
  const Character& c = test::ict();
  render::FaceRenderer r(c, randomized_256());
  const FaceDetector ours;
  dlib::frontal_face_detector theirs = dlib::get_frontal_face_detector();
  Rng rng(11);
  size_t boxes = 0;
  for (int i = 0; i < 8; ++i) {
    const render::Pose pose{rng.uniform(-40, 40), rng.uniform(-15, 15), rng.uniform(-15, 15)};
    const render::Frame f = r.render({}, pose, static_cast<uint64_t>(i));
    dlib::array2d<dlib::rgb_pixel> img(f.image.height, f.image.width);
    for (int y = 0; y < f.image.height; ++y)
      for (int x = 0; x < f.image.width; ++x) {
        const uint8_t* px = &f.image.rgb[static_cast<size_t>(3 * (y * f.image.width + x))];
        img[y][x] = dlib::rgb_pixel(px[0], px[1], px[2]);
      }
    std::vector<dlib::rect_detection> want;
    theirs(img, want, 0.0);
    const std::vector<FaceBox> got = ours.detect_all(f.image);
    ASSERT_EQ(got.size(), want.size()) << "render " << i;
    for (size_t k = 0; k < got.size(); ++k) {
      EXPECT_EQ(got[k].left, static_cast<float>(want[k].rect.left())) << "render " << i;
      EXPECT_EQ(got[k].bottom, static_cast<float>(want[k].rect.bottom())) << "render " << i;
      EXPECT_EQ(got[k].score, want[k].detection_confidence) << "render " << i;
    }
    boxes += got.size();
  }
  EXPECT_GE(boxes, 6u) << "most renders hold a face";
}

TEST(Dlib, MissingOrWrongModelIsAClearError) {
  EXPECT_THROW(LandmarkPredictor("/nonexistent/model.dat"), Error);
  EXPECT_THROW(LandmarkPredictor(test::kCharacterFile), Error);
  // No face in a flat grey picture.
  const FaceDetector det;
  EXPECT_FALSE(det.detect(Image(200, 200, 128)));
}

namespace {
// A landmark model in dlib's own format: one level of `trees`, reading two
// features (anchored at the first two points).
std::filesystem::path one_level_model(const dlib::matrix<float, 0, 1>& initial,
                                      const std::vector<dlib::impl::regression_tree>& trees, const std::string& name) {
  const std::vector<std::vector<dlib::impl::regression_tree>> forests{trees};
  const std::vector<std::vector<unsigned long>> anchors{{0, 1}};
  const std::vector<std::vector<dlib::vector<float, 2>>> deltas{{dlib::vector<float, 2>(0, 0), dlib::vector<float, 2>(0.1f, 0)}};
  std::ostringstream out;
  dlib::serialize(1, out);
  dlib::serialize(initial, out);
  dlib::serialize(forests, out);
  dlib::serialize(anchors, out);
  dlib::serialize(deltas, out);
  const std::filesystem::path file = test::tmp_dir() / name;
  std::ofstream(file, std::ios::binary) << out.str();
  return file;
}
}  // namespace

TEST(Dlib, AModelWhoseTreesDoNotFitIsNamedNotWalked) {
  // dlib's own format with one level of one tree: the predictor walks its
  // trees without bounds checks, so a split reading a feature the level does
  // not have, or a leaf that is not 68 points, must be refused at load.
  auto model = [](unsigned long feature, long leaf_size) {
    dlib::matrix<float, 0, 1> initial(136);
    initial = 0.5f;
    dlib::impl::regression_tree tree;
    tree.splits.push_back({0, feature, 0.0f});
    tree.leaf_values.assign(2, dlib::matrix<float, 0, 1>(leaf_size));
    for (auto& v : tree.leaf_values) v = 0.0f;
    return one_level_model(initial, {tree}, "model.dat");
  };
  EXPECT_NO_THROW(LandmarkPredictor(model(1, 136)));
  EXPECT_NE(test::error_of([&] { LandmarkPredictor(model(2, 136)); }).find("a split's feature is out of range"),
            std::string::npos);
  EXPECT_NE(test::error_of([&] { LandmarkPredictor(model(1, 10)); }).find("a leaf is not 68 points"), std::string::npos);
  // The real model cut short, and a count no file could hold.
  std::string bytes;
  {
    std::ifstream in(kDefaultPredictor, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::filesystem::path cut = test::tmp_dir() / "cut.dat";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_NE(test::error_of([&] { LandmarkPredictor{cut}; }).find("ends inside the trees"), std::string::npos);
  const std::string header = [] {
    std::ostringstream out;
    dlib::serialize(1, out);
    dlib::matrix<float, 0, 1> initial(136);
    initial = 0.5f;
    dlib::serialize(initial, out);
    dlib::serialize(static_cast<unsigned long>(1) << 40, out);  // levels
    return out.str();
  }();
  const std::filesystem::path huge = test::tmp_dir() / "huge.dat";
  std::ofstream(huge, std::ios::binary) << header;
  EXPECT_NE(test::error_of([&] { LandmarkPredictor{huge}; }).find("a count larger than the file"), std::string::npos);
}

TEST(Dlib, TheModelsFloatsAreReadAsDlibReadsThem) {
  // fxr reads the trees' bytes itself (0.73 s of dlib's deserialiser at
  // every start): a leaf holding floats of every magnitude dlib writes
  // (zero, subnormal, tiny, large, both signs) must move the points exactly
  // as dlib's own reading of the same file does.
  dlib::matrix<float, 0, 1> initial(136);
  Rng rng(5);
  for (long i = 0; i < 136; ++i) initial(i) = static_cast<float>(rng.uniform(0.2, 0.8));
  dlib::matrix<float, 0, 1> leaf(136);
  for (long i = 0; i < 136; ++i) {
    const double magnitude = std::pow(10.0, rng.uniform(-44, 1));
    leaf(i) = static_cast<float>(i % 2 ? -magnitude : magnitude);
  }
  leaf(0) = 0.0f;
  leaf(1) = 1e-40f;  // subnormal
  leaf(2) = -3.5e-39f;
  dlib::impl::regression_tree tree;
  tree.splits.push_back({0, 1, 0.25f});
  tree.leaf_values.assign(2, leaf);  // either way the walk goes, the same leaf
  const std::filesystem::path file = one_level_model(initial, {tree, tree}, "floats.dat");
  // dlib's reading of the leaves: the initial shape plus both trees' leaf.
  std::vector<std::vector<dlib::impl::regression_tree>> theirs;
  {
    std::ifstream in(file, std::ios::binary);
    int version = 0;
    dlib::matrix<float, 0, 1> init;
    dlib::deserialize(version, in);
    dlib::deserialize(init, in);
    dlib::deserialize(theirs, in);
  }
  dlib::matrix<float, 0, 1> shape = initial;
  for (const auto& t : theirs[0]) shape += t.leaf_values[0];
  const Image img(120, 100, 128);
  const FaceBox box{10, 12, 90, 95, 1};
  const Points68 ours = LandmarkPredictor(file).predict(img, box);
  const dlib::point_transform_affine to_image =
      dlib::impl::unnormalizing_tform(dlib::rectangle(10, 12, 90, 95));
  for (unsigned i = 0; i < 68; ++i) {
    const dlib::dpoint p = to_image(dlib::impl::location(shape, i));
    EXPECT_EQ(ours[i].x(), static_cast<float>(p.x())) << "point " << i;
    EXPECT_EQ(ours[i].y(), static_cast<float>(p.y())) << "point " << i;
  }
}

}  // namespace
}  // namespace fxr::face
