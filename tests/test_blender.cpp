// The headless-Blender backend against the Embree renderer: the same frames
// drawn by Blender's Cycles must show the same head (silhouette IoU) and give
// the detector the same landmarks. Needs blender (scripts/setup.sh).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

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
