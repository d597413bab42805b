// The headless-Blender backend against the Embree renderer: the same frames
// drawn by Blender's Cycles must show the same head (silhouette IoU) and give
// the detector the same landmarks. Needs blender (scripts/setup.sh).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <tuple>

#include "core/random.hpp"
#include "face/detector.hpp"
#include "render/blender_backend.hpp"
#include "test_util.hpp"

namespace fxr::render {
namespace {

// Pixels whose primary ray hits the drawn mesh (the renderer's BVH is posed
// for the frame it rendered last).
std::vector<uint8_t> embree_mask(const FaceRenderer& r, const Pose& pose) {
  const Camera cam = r.camera(pose);
  std::vector<uint8_t> m(size_t(cam.width()) * size_t(cam.height()), 0);
  const Eigen::Vector3f o = cam.origin().cast<float>();
  for (int y = 0; y < cam.height(); ++y) {
    for (int x = 0; x < cam.width(); ++x) {
      m[size_t(y) * size_t(cam.width()) + size_t(x)] = r.tracer().intersect(o, cam.direction(x, y).cast<float>()) ? 1 : 0;
    }
  }
  return m;
}

TEST(BlenderBackend, MatchesEmbreeSilhouettesAndDetectedLandmarks) {
  RenderConfig cfg;
  cfg.width = cfg.height = 256;
  FaceRenderer embree(test::ict(), cfg), geometry(test::ict(), cfg);
  BlenderRenderer blender(geometry, test::kCharacterFile);
  Rng rng(11);
  std::vector<RenderRequest> requests;
  for (int i = 0; i < 20; ++i) {
    RenderRequest r;
    const int active = 1 + static_cast<int>(rng.uniform() * 3);
    for (int k = 0; k < active; ++k) {
      const auto t = static_cast<size_t>(rng.uniform() * static_cast<double>(test::ict().targets.size()));
      if (std::none_of(r.weights.begin(), r.weights.end(), [t](const auto& w) { return w.first == t; })) {
        r.weights.emplace_back(t, static_cast<float>(rng.uniform(0.3, 1.0)));
      }
    }
    r.pose = {rng.uniform(-25, 25), rng.uniform(-10, 10), rng.uniform(-8, 8)};
    requests.push_back(r);
  }
  const std::vector<Frame> frames = blender.render(requests);
  ASSERT_EQ(frames.size(), requests.size());
  ASSERT_EQ(blender.coverage().size(), requests.size());

  const face::FaceDetector detector;
  const face::LandmarkPredictor predictor;
  double worst_iou = 1, sum_px = 0, worst_px = 0;
  int compared = 0;
  for (size_t i = 0; i < requests.size(); ++i) {
    const Frame e = embree.render(requests[i].weights, requests[i].pose);
    // The same posed mesh: the exactly projected landmarks are the same.
    for (size_t j = 0; j < kNumLandmarks; ++j) EXPECT_EQ(e.landmarks.points[j], frames[i].landmarks.points[j]);
    const std::vector<uint8_t> me = embree_mask(embree, requests[i].pose);
    size_t inter = 0, uni = 0;
    for (size_t p = 0; p < me.size(); ++p) {
      const bool b = blender.coverage()[i][p] > 127;
      inter += (me[p] && b) ? 1 : 0;
      uni += (me[p] || b) ? 1 : 0;
    }
    const double iou = static_cast<double>(inter) / static_cast<double>(std::max<size_t>(1, uni));
    worst_iou = std::min(worst_iou, iou);
    EXPECT_GE(iou, 0.97) << "sample " << i;

    const auto be = detector.detect(e.image), bb = detector.detect(frames[i].image);
    ASSERT_TRUE(be.has_value()) << "embree render " << i << " has no face";
    ASSERT_TRUE(bb.has_value()) << "blender render " << i << " has no face";
    const face::Points68 pe = predictor.predict(e.image, *be), pb = predictor.predict(frames[i].image, *bb);
    double d = 0;
    for (size_t j = 0; j < kNumLandmarks; ++j) d += static_cast<double>((pe[j] - pb[j]).norm());
    d /= kNumLandmarks;
    sum_px += d;
    worst_px = std::max(worst_px, d);
    ++compared;
  }
  const double mean_px = sum_px / compared;
  std::printf("Blender vs Embree on %d frames at 256x256: silhouette IoU >= %.4f; dlib landmarks %.2f px apart "
              "on average (worst frame %.2f px)\n",
              compared, worst_iou, mean_px, worst_px);
  EXPECT_LE(mean_px, 2.0);
}

TEST(BlenderBackend, DrawsTheCharactersTexturesAsEmbreeDoes) {
  // The face part red on the subject's right, blue on the left (test_render's
  // check), through Blender's own import of the file's texture.
  const Character t = test::textured_ict(test::halves_png(64, 64, {200, 40, 40}, {40, 40, 200}));
  const auto file = test::tmp_dir() / "textured_blender.glb";
  save_character(t, file);
  RenderConfig cfg;
  cfg.width = cfg.height = 128;
  FaceRenderer embree(t, cfg), geometry(t, cfg);
  BlenderRenderer blender(geometry, file);
  const std::vector<Frame> frames = blender.render({RenderRequest{}});
  ASSERT_EQ(frames.size(), 1u);
  const Frame e = embree.render({}, {});
  for (const auto& [a, b, red] : {std::tuple{3, 31, true}, std::tuple{13, 35, false}}) {
    const Eigen::Vector2f m = 0.5f * (e.landmarks.points[size_t(a)] + e.landmarks.points[size_t(b)]);
    const int x = int(std::lround(m.x())), y = int(std::lround(m.y()));
    const uint8_t* pe = e.image.at(x, y);
    const uint8_t* pb = frames[0].image.at(x, y);
    const int hi = red ? 0 : 2, lo = red ? 2 : 0;
    EXPECT_GT(int(pb[hi]), int(pb[lo]) + 60) << (red ? "Blender: the right cheek is red" : "Blender: the left cheek is blue");
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(int(pb[ch]), int(pe[ch]), 25) << "channel " << ch;
  }
  // The untextured parts keep fxr's colours: the scalp, just below the head's top.
  const int x = cfg.width * 2 / 5;
  int top = 0;
  while (top < cfg.height - 1 && blender.coverage()[0][size_t(top) * size_t(cfg.width) + size_t(x)] < 128) ++top;
  const uint8_t* pe = e.image.at(x, top + 3);
  const uint8_t* pb = frames[0].image.at(x, top + 3);
  for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(int(pb[ch]), int(pe[ch]), 25) << "scalp, channel " << ch;
  EXPECT_LT(std::abs(int(pb[0]) - int(pb[2])), 60) << "the scalp is skin, neither red nor blue";

  // Normal maps bend the shading the same way in both: tilted towards +u
  // (the subject's left) and towards the map's +Y (up the image, against +v).
  const std::string halves = test::halves_png(64, 64, {200, 40, 40}, {40, 40, 200});
  for (const std::array<uint8_t, 3> tilt : {std::array<uint8_t, 3>{218, 128, 218}, std::array<uint8_t, 3>{128, 218, 218}}) {
    const Character n = test::textured_ict(halves, test::halves_png(8, 8, tilt, tilt));
    const auto nfile = test::tmp_dir() / "normal_blender.glb";
    save_character(n, nfile);
    FaceRenderer ne(n, cfg), ng(n, cfg);
    BlenderRenderer nb(ng, nfile);
    const Frame fe = ne.render({}, {}), fb = nb.render({RenderRequest{}})[0];
    // The change of brightness over the image's halves (left / right, top /
    // bottom) against the face without the map.
    double de[2] = {0, 0}, db[2] = {0, 0};
    for (int y = 0; y < cfg.height; ++y) {
      for (int xx = 0; xx < cfg.width; ++xx) {
        const size_t p = 3 * (size_t(y) * size_t(cfg.width) + size_t(xx));
        if (blender.coverage()[0][p / 3] < 250) continue;
        const int side = tilt[0] > 128 ? (xx < cfg.width / 2 ? 0 : 1) : (y < cfg.height / 2 ? 0 : 1);
        for (int ch = 0; ch < 3; ++ch) {
          de[side] += int(fe.image.rgb[p + size_t(ch)]) - int(e.image.rgb[p + size_t(ch)]);
          db[side] += int(fb.image.rgb[p + size_t(ch)]) - int(frames[0].image.rgb[p + size_t(ch)]);
        }
      }
    }
    std::printf("normal map (%d,%d,%d): brightness change by half, Embree %.0f / %.0f, Blender %.0f / %.0f\n", tilt[0],
                tilt[1], tilt[2], de[0], de[1], db[0], db[1]);
    // Which half gains against the other says which way the normals turned.
    EXPECT_GT(std::abs(de[0] - de[1]), 10000.0);
    EXPECT_GT((de[0] - de[1]) * (db[0] - db[1]), 0.0) << "the normals turned the same way";
  }
}

TEST(BlenderBackend, BadInputGetsOneClearLine) {
  RenderConfig cfg;
  cfg.width = cfg.height = 64;
  FaceRenderer geometry(test::ict(), cfg);
  cfg.blender.executable = "no-such-blender-here";
  FaceRenderer missing(test::ict(), cfg);
  EXPECT_NE(test::error_of([&] { BlenderRenderer(missing, test::kCharacterFile); }).find("is not on PATH"),
            std::string::npos);
  // A Blender that crashes: a stand-in that dies of SIGSEGV after a message.
  const auto crash = test::tmp_dir() / "crashing-blender";
  {
    std::ofstream f(crash);
    f << "#!/bin/sh\necho 'Writing: /tmp/blender.crash.txt'\necho 'Segmentation fault (core dumped)' >&2\nkill -SEGV $$\n";
  }
  std::filesystem::permissions(crash, std::filesystem::perms::owner_all);
  RenderConfig crashing = cfg;
  crashing.blender.executable = crash.string();
  FaceRenderer g2(test::ict(), crashing);
  BlenderRenderer b2(g2, test::kCharacterFile);
  const std::string crashed = test::error_of([&] { b2.render({{}}); });
  EXPECT_NE(crashed.find("signal 11"), std::string::npos) << crashed;
  EXPECT_NE(crashed.find("Segmentation fault"), std::string::npos) << crashed;
  // A character Blender cannot import: Blender's importer's own words.
  const auto broken = test::tmp_dir() / "broken.glb";
  {
    std::ifstream in(test::kCharacterFile, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(broken, std::ios::binary) << bytes.substr(0, bytes.size() / 3);
  }
  BlenderRenderer b3(geometry, broken);
  const std::string not_imported = test::error_of([&] { b3.render({{}}); });
  EXPECT_NE(not_imported.find("Blender cannot import"), std::string::npos) << not_imported;
  EXPECT_EQ(not_imported.find('\n'), std::string::npos) << not_imported;
}

}  // namespace
}  // namespace fxr::render
