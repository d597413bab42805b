// Datagen: the Reasonable Array, samplers over 100k draws, configs, and the
// generator's determinism, shards and file format.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "core/atomic_file.hpp"
#include "core/dataset.hpp"
#include "core/error.hpp"
#include "core/image.hpp"
#include "datagen/config.hpp"
#include "datagen/dataset_stats.hpp"
#include "datagen/generator.hpp"
#include "datagen/reasonable.hpp"
#include "datagen/samplers.hpp"
#include "face/crops.hpp"
#include "render/face_renderer.hpp"
#include "test_util.hpp"

namespace fxr::datagen {
namespace {

namespace fs = std::filesystem;

const fs::path kConfigs = FXR_CONFIGS_DIR;

using test::error_of;

fs::path write_tmp(const std::string& name, const std::string& text) {
  const fs::path p = test::tmp_dir() / name;
  std::ofstream(p) << text;
  return p;
}

TEST(Reasonable, IctArrayLoadsWithItsRules) {
  const Character& c = test::ict();
  const ReasonableArray r = ReasonableArray::load(kConfigs / "reasonable.yaml", c);
  EXPECT_EQ(r.size(), 53u);
  EXPECT_EQ(r.forbidden_pairs(), 34u);
  const size_t blink = *c.find_target("eyeBlinkLeft"), wide = *c.find_target("eyeWideLeft");
  EXPECT_FALSE(r.allowed(blink, wide));
  EXPECT_FALSE(r.allowed(wide, blink));
  EXPECT_TRUE(r.allowed(blink, *c.find_target("eyeWideRight")));
  ASSERT_EQ(r.requires_rules().size(), 1u);
  EXPECT_EQ(r.requires_rules()[0].first, *c.find_target("mouthClose"));
  EXPECT_EQ(r.requires_rules()[0].second, *c.find_target("jawOpen"));
  EXPECT_GE(r.max_compatible(), 5u);
}

TEST(Reasonable, BadFilesNameTheProblem) {
  const Character& c = test::ict();
  const auto unknown = write_tmp("r1.yaml", "exclusive_pairs:\n  - [jawOpen, jawOpn]\n");
  EXPECT_EQ(error_of([&] { ReasonableArray::load(unknown, c); }),
            "r1.yaml: exclusive_pairs[0]: 'jawOpn' is not a blendshape of the character");
  const auto self = write_tmp("r2.yaml", "exclusive_pairs:\n  - [jawOpen, jawOpen]\n");
  EXPECT_NE(error_of([&] { ReasonableArray::load(self, c); }).find("cannot exclude itself"), std::string::npos);
  const auto contradiction = write_tmp("r3.yaml", "exclusive_pairs:\n  - [mouthClose, jawOpen]\nrequires:\n  mouthClose: jawOpen\n");
  EXPECT_NE(error_of([&] { ReasonableArray::load(contradiction, c); }).find("but the pair is excluded"), std::string::npos);
  const auto typo = write_tmp("r4.yaml", "exclusive_pair: []\n");
  EXPECT_EQ(error_of([&] { ReasonableArray::load(typo, c); }), "r4.yaml: unknown key 'exclusive_pair' (line 1)");
}

TEST(Reasonable, PostProcessingZeroesTheSmallerOfAnUnreasonablePair) {
  ReasonableArray r(4);
  r.forbid(0, 1);
  std::vector<float> w{0.3f, 0.7f, 0.5f, 0.0f};
  r.apply(w);
  EXPECT_EQ(w, (std::vector<float>{0.0f, 0.7f, 0.5f, 0.0f}));
}

TEST(Samplers, ExpressionsObeyEveryConstraintOver100kDraws) {
  const Character& c = test::ict();
  const ReasonableArray r = ReasonableArray::load(kConfigs / "reasonable.yaml", c);
  ExpressionSpec spec;
  const ExpressionSampler s(spec, r);
  const size_t close = *c.find_target("mouthClose"), jaw = *c.find_target("jawOpen");
  std::vector<size_t> counts(7, 0);
  size_t with_close = 0;
  for (uint64_t i = 0; i < 100000; ++i) {
    Rng rng(5, i);
    const Weights w = s.sample(rng);
    ASSERT_LE(w.size(), 5u);
    ++counts[w.size()];
    float w_close = 0, w_jaw = 0;
    for (size_t a = 0; a < w.size(); ++a) {
      ASSERT_GT(w[a].second, 0.0f);
      ASSERT_LE(w[a].second, 1.0f);
      if (a) {
        ASSERT_LT(w[a - 1].first, w[a].first) << "sorted, no repeats";
      }
      for (size_t b = a + 1; b < w.size(); ++b) {
        ASSERT_TRUE(r.allowed(w[a].first, w[b].first)) << c.targets[w[a].first].name << " + " << c.targets[w[b].first].name;
      }
      if (w[a].first == close) w_close = w[a].second;
      if (w[a].first == jaw) w_jaw = w[a].second;
    }
    ASSERT_LE(w_close, w_jaw) << "mouthClose <= jawOpen";
    with_close += w_close > 0;
  }
  EXPECT_NEAR(double(counts[0]) / 1e5, 0.05, 0.005) << "neutral_fraction";
  for (size_t n = 1; n <= 5; ++n) EXPECT_GT(counts[n], 15000u) << "count " << n;
  EXPECT_GT(with_close, 1000u) << "mouthClose still occurs (with jawOpen)";
}

TEST(Samplers, ABoostMakesItsTargetsCommonAndNoBoostDrawsAsBefore) {
  const Character& c = test::ict();
  const ReasonableArray r = ReasonableArray::load(kConfigs / "reasonable.yaml", c);
  ExpressionSpec spec;
  const ExpressionSampler plain(spec, r);
  const size_t puff = *c.find_target("cheekPuffLeft"), sneer = *c.find_target("noseSneerRight");
  spec.boost_fraction = 0.5;
  const ExpressionSampler boosted(spec, r, {puff, sneer});
  spec.boost_fraction = 0;
  const ExpressionSampler off(spec, r, {puff, sneer});
  size_t with = 0, with_plain = 0;
  for (uint64_t i = 0; i < 20000; ++i) {
    Rng a(3, i), b(3, i), d(3, i);
    const Weights w = boosted.sample(a);
    auto has = [&](const Weights& x) {
      return std::any_of(x.begin(), x.end(), [&](const auto& p) { return p.first == puff || p.first == sneer; });
    };
    with += has(w);
    with_plain += has(plain.sample(b));
    ASSERT_EQ(off.sample(d), plain.sample(b = Rng(3, i))) << "boost_fraction 0 takes no extra draw";
    for (size_t x = 0; x < w.size(); ++x) {
      for (size_t y = x + 1; y < w.size(); ++y) ASSERT_TRUE(r.allowed(w[x].first, w[y].first));
    }
  }
  EXPECT_GT(double(with) / 20000, 0.5) << "half start from a boosted target, some others draw one anyway";
  EXPECT_LT(double(with) / 20000, 0.6);
  EXPECT_LT(double(with_plain) / 20000, 0.15);
}

TEST(Samplers, ASetIsDrawnTogetherAtOneWeightWithinItsSpread) {
  const Character& c = test::ict();
  const ReasonableArray r = ReasonableArray::load(kConfigs / "reasonable.yaml", c);
  ExpressionSpec spec;
  const ExpressionSampler plain(spec, r);
  const std::vector<size_t> brows{*c.find_target("browInnerUpLeft"), *c.find_target("browInnerUpRight"),
                                  *c.find_target("browOuterUpLeft"), *c.find_target("browOuterUpRight")};
  spec.together_fraction = 0.3;
  spec.together_spread = 0.5;
  const ExpressionSampler together(spec, r, {}, {brows});
  size_t all_four = 0;
  for (uint64_t i = 0; i < 20000; ++i) {
    Rng a(5, i);
    const Weights w = together.sample(a);
    std::vector<float> set;
    for (const auto& [t, v] : w) {
      if (std::find(brows.begin(), brows.end(), t) != brows.end()) set.push_back(v);
    }
    ASSERT_LE(w.size(), 5u);
    for (size_t x = 0; x < w.size(); ++x) {
      for (size_t y = x + 1; y < w.size(); ++y) ASSERT_TRUE(r.allowed(w[x].first, w[y].first));
    }
    if (set.size() == 4) {
      ++all_four;
      // One weight times a factor in [0.5, 1] each: no member under half another.
      const auto [lo, hi] = std::minmax_element(set.begin(), set.end());
      ASSERT_GE(*lo, 0.5f * *hi - 1e-6f);
    }
  }
  EXPECT_NEAR(double(all_four) / 20000, 0.3, 0.015) << "three in ten samples raise the whole brow";
  // Without sets the sampler takes no extra draw: datasets keep their bytes.
  spec.together_fraction = 0;
  const ExpressionSampler off(spec, r, {}, {brows});
  for (uint64_t i = 0; i < 1000; ++i) {
    Rng a(5, i), b(5, i);
    ASSERT_EQ(off.sample(a), plain.sample(b));
  }
  // A set the Reasonable Array forbids, or larger than max_active, is refused.
  spec.together_fraction = 0.3;
  const size_t down = *c.find_target("browDownLeft");
  EXPECT_NE(error_of([&] { ExpressionSampler(spec, r, {}, {{brows[0], down}}); }).find("forbids"), std::string::npos);
  spec.max_active = 3;
  spec.count_weights = {1, 1, 1};
  EXPECT_NE(error_of([&] { ExpressionSampler(spec, r, {}, {brows}); }).find("more than max_active"), std::string::npos);
}

TEST(Samplers, ImpossibleDistributionsAreErrors) {
  ReasonableArray all_exclusive(6);
  for (size_t a = 0; a < 6; ++a)
    for (size_t b = a + 1; b < 6; ++b) all_exclusive.forbid(a, b);
  ExpressionSpec spec;  // asks for up to 5 together
  EXPECT_NE(error_of([&] { ExpressionSampler(spec, all_exclusive); }).find("allows at most 1"), std::string::npos);
  spec.max_active = 1;
  spec.count_weights = {1};
  EXPECT_NO_THROW(ExpressionSampler(spec, all_exclusive));
}

TEST(Samplers, PosesStayInsideTheirLimitsOver100kDraws) {
  PoseSpec spec;
  const PoseSampler s(spec);
  double sum = 0, sq = 0;
  for (uint64_t i = 0; i < 100000; ++i) {
    Rng rng(7, i);
    const render::Pose p = s.sample(rng);
    ASSERT_LE(std::abs(p.yaw_deg), spec.yaw.limit);
    ASSERT_LE(std::abs(p.pitch_deg), spec.pitch.limit);
    ASSERT_LE(std::abs(p.roll_deg), spec.roll.limit);
    sum += p.yaw_deg;
    sq += p.yaw_deg * p.yaw_deg;
  }
  EXPECT_NEAR(sum / 1e5, 0.0, 0.3);
  EXPECT_NEAR(std::sqrt(sq / 1e5), 17.3, 0.5) << "sigma 18 truncated at 45";
  // A bank: draws stay near its poses and inside the limits.
  spec.source = PoseSource::Bank;
  spec.bank = write_tmp("bank.csv", "yaw,pitch,roll\n10,5,0\n-44,0,3\n");
  const PoseSampler b(spec);
  EXPECT_EQ(b.bank_size(), 2u);
  for (uint64_t i = 0; i < 10000; ++i) {
    Rng rng(8, i);
    const render::Pose p = b.sample(rng);
    ASSERT_LE(std::abs(p.yaw_deg), spec.yaw.limit);
    ASSERT_TRUE(std::abs(p.yaw_deg - 10) < 12 || std::abs(p.yaw_deg + 44) < 12) << p.yaw_deg;
  }
  spec.bank = write_tmp("bad.csv", "10,5,0\n10,x,0\n");
  EXPECT_EQ(error_of([&] { PoseSampler{spec}; }), spec.bank.string() + ":2: expected yaw,pitch,roll in degrees");
  spec.bank = write_tmp("trailing.csv", "10,5,0\n10,5,0.5x\n");  // nothing after the third number
  EXPECT_EQ(error_of([&] { PoseSampler{spec}; }), spec.bank.string() + ":2: expected yaw,pitch,roll in degrees");
}

TEST(Config, DefaultsFileMatchesBuiltInsAndBadKeysAreNamed) {
  const DatagenConfig file = load_datagen_config(kConfigs / "datagen.yaml");
  const DatagenConfig def = default_datagen_config();
  EXPECT_EQ(file.count, def.count);
  EXPECT_EQ(file.image_size, def.image_size);
  EXPECT_EQ(file.identity.sigma, def.identity.sigma);
  EXPECT_EQ(file.expression.count_weights, def.expression.count_weights);
  EXPECT_EQ(file.pose.yaw.sigma, def.pose.yaw.sigma);
  EXPECT_EQ(file.render.randomize.enabled, def.render.randomize.enabled);
  // Datasets render the key light with hard shadows, though the renderer's own is soft.
  const std::vector<render::LightSpec> renderers = render::RenderConfig().lights;
  ASSERT_EQ(def.render.lights.size(), renderers.size());
  EXPECT_GT(renderers.at(0).angle_deg, 0);
  for (size_t i = 0; i < def.render.lights.size(); ++i) {
    EXPECT_EQ(def.render.lights[i].angle_deg, 0) << i;
    EXPECT_EQ(file.render.lights[i].angle_deg, 0) << i;
  }
  EXPECT_EQ(file.detect_face_px, def.detect_face_px);
  EXPECT_EQ(file.expression.reasonable, kConfigs / "reasonable.yaml");

  const auto typo = write_tmp("d1.yaml", "count: 10\npose:\n  yaw: {sigma: 5, limt: 3}\n");
  EXPECT_EQ(error_of([&] { load_datagen_config(typo); }), "d1.yaml.pose.yaw: unknown key 'limt' (line 3)");
  const auto type = write_tmp("d2.yaml", "count: many\n");
  EXPECT_EQ(error_of([&] { load_datagen_config(type); }), "d2.yaml.count (line 1): wrong type or value");
  const auto zero = write_tmp("d3.yaml", "expression:\n  max_active: 0\n  count_weights: []\n");
  EXPECT_NE(error_of([&] { load_datagen_config(zero); }).find("max_active must be >= 1"), std::string::npos);
  // The shipped file draws the brow raise as one set; the built-in draws none.
  EXPECT_EQ(def.expression.together, "");
  EXPECT_EQ(def.expression.together_fraction, 0);
  EXPECT_EQ(file.expression.together, "browInnerUpLeft+browInnerUpRight+browOuterUpLeft+browOuterUpRight");
  EXPECT_EQ(file.expression.together_fraction, 0.25);
  const auto share = write_tmp("d4.yaml", "expression:\n  together: a+b\n  together_fraction: 2\n");
  EXPECT_NE(error_of([&] { load_datagen_config(share); }).find("together_fraction must be in [0,1]"), std::string::npos);
  // A set naming a target the character lacks keeps the others (a warning
  // names it); one left with a single member is no set.
  DatagenConfig lacking = default_datagen_config();
  lacking.count = 40;
  lacking.image_size = 128;
  lacking.landmarks = lacking.face_box = PointSource::Projected;
  lacking.expression.together = "browInnerUpLeft+browRaise,browInnerUpRight+browOuterUpRight+browFrown";
  lacking.expression.together_fraction = 1;
  lacking.expression.reasonable = kConfigs / "reasonable.yaml";
  Generator g(test::ict(), test::kCharacterFile, lacking);
  const size_t inner = *test::ict().find_target("browInnerUpRight"), outer = *test::ict().find_target("browOuterUpRight");
  for (uint64_t i = 0; i < 3; ++i) {
    const std::vector<float>& w = g.sample(i).data.weights;
    EXPECT_GT(w.at(inner), 0) << "sample " << i << ": every sample draws the one set left";
    EXPECT_GT(w.at(outer), 0) << "sample " << i;
  }
}

TEST(Config, TheRecordedOverridesWinOverTheYamlsOwnKeys) {
  // configs/datagen.yaml sets seed 1; `fxr datagen --seed 7 --landmarks
  // projected --count 30` records its overrides after the YAML, and whoever
  // reads the dataset's config back (dataset show, reprojection) gets them.
  DatagenConfig c = load_datagen_config(kConfigs / "datagen.yaml");
  ASSERT_EQ(c.seed, 1u);
  c.seed = 7;
  c.count = 30;
  c.landmarks = c.face_box = PointSource::Projected;
  const std::string text = recorded_config_text(c);
  EXPECT_EQ(text.substr(0, c.source_text.size()), c.source_text) << "the YAML as given comes first";
  const DatagenConfig back = parse_datagen_config(text, "ds.h5:config", kConfigs);
  EXPECT_EQ(back.seed, 7u);
  EXPECT_EQ(back.count, 30);
  EXPECT_EQ(back.landmarks, PointSource::Projected);
  EXPECT_EQ(back.face_box, PointSource::Projected);
  EXPECT_EQ(back.pose.yaw.sigma, c.pose.yaw.sigma);
  EXPECT_EQ(error_of([&] { parse_datagen_config(text + "sed: 3\n", "ds.h5:config", kConfigs); }),
            "ds.h5:config (overrides): unknown key 'sed' (line 7)");
}

TEST(Config, EveryNestedKeyReachesItsMemberAndEnumsAreNamed) {
  const auto f = write_tmp("d4.yaml",
                           "landmarks: projected\npose:\n  source: bank\n  bank: poses.csv\n"
                           "  pitch: {mean: 2, sigma: 3, limit: 20}\nalignment: {all_points: true, size: 96}\n"
                           "identity: {every: 7}\nexpression: {reasonable: r.yaml}\n");
  const DatagenConfig c = load_datagen_config(f);
  EXPECT_EQ(c.landmarks, PointSource::Projected);
  EXPECT_EQ(c.face_box, PointSource::Detector) << "unset keys keep their defaults";
  EXPECT_EQ(c.pose.source, PoseSource::Bank);
  EXPECT_EQ(c.pose.bank, f.parent_path() / "poses.csv") << "paths are relative to the file";
  EXPECT_EQ(c.expression.reasonable, f.parent_path() / "r.yaml");
  EXPECT_EQ(c.pose.pitch.mean, 2);
  EXPECT_EQ(c.pose.pitch.sigma, 3);
  EXPECT_EQ(c.pose.pitch.limit, 20);
  EXPECT_EQ(c.pose.yaw.sigma, default_datagen_config().pose.yaw.sigma);
  EXPECT_TRUE(c.align_all_points);
  EXPECT_EQ(c.align_size, 96);
  EXPECT_EQ(c.identity.every, 7);
  const auto bad_enum = write_tmp("d5.yaml", "pose: {source: bnk}\n");
  EXPECT_EQ(error_of([&] { load_datagen_config(bad_enum); }), "d5.yaml.pose.source: must be parametric or bank, not 'bnk'");
  const auto bad_axis = write_tmp("d6.yaml", "pose: {roll: {limit: 100}}\n");
  EXPECT_EQ(error_of([&] { load_datagen_config(bad_axis); }),
            bad_axis.string() + ": datagen: pose.roll: need sigma >= 0 and 0 <= limit <= 90");
}

TEST(DatasetStats, CountsMissesActiveTargetsPosesAndDetectorError) {
  Dataset d;
  d.resize(2, 3);
  d.blendshape_names = {"a", "b", std::string(600, 'c')};  // a name longer than any line buffer
  d.total_count = 2;
  d.attempts = {1, 3};  // two misses
  d.weights = {0.5f, 0, 0.2f, 0, 0, 0};
  d.pose = {10, -4, 0, -20, 2, 6};
  for (size_t i = 0; i < 2; ++i) {
    for (size_t j = 0; j < kNumLandmarks; ++j) {
      const float x = j == 45 ? 150.0f : 100.0f;  // outer eye corners 50 px apart
      d.image_landmarks_projected[i * kLandmarkFloats + 2 * j] = x;
      d.image_landmarks_projected[i * kLandmarkFloats + 2 * j + 1] = 80;
      d.image_landmarks[i * kLandmarkFloats + 2 * j] = x + 3;  // every detector point 5 px off
      d.image_landmarks[i * kLandmarkFloats + 2 * j + 1] = 84;
    }
  }
  const DatasetStats st = dataset_stats(d);
  EXPECT_EQ(st.draws, 4u);
  EXPECT_NEAR(st.landmark_error_px, 5.0, 1e-6);
  EXPECT_NEAR(st.landmark_error_iod, 0.1, 1e-6);
  EXPECT_EQ(st.active_hist, (std::vector<size_t>{1, 0, 1, 0}));
  EXPECT_EQ(st.active, (std::vector<size_t>{1, 0, 1}));
  EXPECT_DOUBLE_EQ(st.pose[0].min, -20);
  EXPECT_DOUBLE_EQ(st.pose[0].max, 10);
  EXPECT_DOUBLE_EQ(st.pose[0].mean, -5);
  EXPECT_DOUBLE_EQ(st.pose[0].sd, 15);
  EXPECT_DOUBLE_EQ(st.pose[2].sd, 3);
  const std::string report = dataset_report(d, "x.h5");
  EXPECT_EQ(report.rfind("x.h5: 2 samples (samples 0-1 of 2), 3 blendshapes\n", 0), 0u) << report;
  EXPECT_NE(report.find("detector: 2 misses in 4 draws (50.00%)"), std::string::npos) << report;
  EXPECT_NE(report.find("mean 5.00 px in the image (10.0% of the eye-corner distance)"), std::string::npos) << report;
  EXPECT_NE(report.find("active targets per sample:  0: 50.0%  2: 50.0%\n"), std::string::npos) << report;
  EXPECT_NE(report.find("  " + std::string(600, 'c') + "  50.0%\n"), std::string::npos) << "names are never cut";
  Dataset empty;
  EXPECT_EQ(dataset_report(empty, "e.h5").find("detector:"), std::string::npos) << "no samples: the record only";
  EXPECT_THROW(dataset_stats(empty), Error);
}

TEST(Dataset, TheSealRefusesChangedBytesBeforeLibhdf5ReadsThem) {
  Dataset d;
  d.resize(3, 2);
  d.blendshape_names = {"jawOpen", "mouthSmileLeft"};
  d.weights = {0.25f, 0, 0, 0.75f, 0.123456f, 0};
  d.template_points.assign(kLandmarkFloats, 64.0f);
  d.settings = {{"identity_every", 50}};
  const fs::path file = test::tmp_dir() / "sealed.h5", again = test::tmp_dir() / "sealed2.h5";
  write_dataset(d, file);
  write_dataset(d, again);
  const std::string bytes = read_file(file);
  EXPECT_EQ(bytes, read_file(again)) << "same dataset, same bytes";
  EXPECT_EQ(bytes.rfind("fxr-hdf5-seal fnv1a64 ", 0), 0u);
  const Dataset back = read_dataset(file);
  EXPECT_EQ(back.weights, d.weights);
  EXPECT_EQ(back.blendshape_names, d.blendshape_names);
  EXPECT_EQ(back.settings, d.settings);

  const std::string refused = ": its bytes differ from the checksum in its fxr seal";
  // An edit in place (as h5py would make it): one weight's bytes changed.
  const float old_weight = 0.123456f, new_weight = 0.5f;
  const std::string from(reinterpret_cast<const char*>(&old_weight), 4), to(reinterpret_cast<const char*>(&new_weight), 4);
  const size_t at = bytes.find(from);
  ASSERT_NE(at, std::string::npos);
  std::string edited = bytes;
  edited.replace(at, 4, to);
  write_file_atomic(file, edited);
  EXPECT_NE(error_of([&] { read_dataset(file); }).find(file.string() + refused), std::string::npos);
  EXPECT_EQ(read_dataset(file, Seal::Ignore).weights[4], 0.5f) << "fxr dataset rehash reads it as it is";
  write_file_atomic(file, bytes.substr(0, bytes.size() - 100));
  EXPECT_NE(error_of([&] { read_dataset(file); }).find(refused), std::string::npos) << "truncated";
  // A sealed file whose bytes became the ones that make libhdf5 1.10 read
  // past its buffers (tests/fuzz/known): refused before libhdf5 opens it.
  std::string seal = "fxr-hdf5-seal fnv1a64 0123456789abcdef bytes 100\n";
  seal.resize(512, '\0');
  write_file_atomic(file, seal + read_file(kConfigs.parent_path() /
                                           "tests/fuzz/known/dataset/crash-5b864634d9b62b37385a20218b4d81de5de0e384"));
  EXPECT_NE(error_of([&] { read_dataset(file); }).find(refused), std::string::npos);
}

// Small, fast runs: projected landmarks (no detector) unless stated.
DatagenConfig small_config(int count, const std::string& landmarks = "projected") {
  DatagenConfig c = default_datagen_config();
  c.count = count;
  c.seed = 3;
  c.image_size = 128;
  c.render.width = c.render.height = 128;
  c.identity.every = 10;
  c.landmarks = c.face_box = parse_point_source(landmarks);
  c.expression.reasonable = kConfigs / "reasonable.yaml";
  c.source_text = "# test config " + landmarks;
  return c;
}

RunOptions options(const fs::path& out, unsigned threads = 2) {
  RunOptions o;
  o.out = out;
  o.threads = threads;
  o.quiet = true;
  return o;
}

TEST(Generator, SameSeedSameBytesWhateverTheThreads) {
  const Character& c = test::ict();
  Generator g(c, test::kCharacterFile, small_config(45));
  const fs::path a = test::tmp_dir() / "g_a.h5", b = test::tmp_dir() / "g_b.h5";
  const RunReport r = g.run(options(a, 2));
  EXPECT_EQ(r.samples, 45u);
  g.run(options(b, 1));
  EXPECT_EQ(read_file(a), read_file(b));
  EXPECT_FALSE(fs::exists(a.string() + ".parts")) << "parts folder removed after success";
  const Dataset d = read_dataset(a);
  ASSERT_EQ(d.count, 45u);
  EXPECT_EQ(d.identity[0], 0u);
  EXPECT_EQ(d.identity[44], 4u) << "a new identity every 10 samples";
  // Sample i regenerates alone exactly as in the run.
  const Generator::Sample s = g.sample(17);
  for (size_t j = 0; j < 136; ++j) ASSERT_EQ(s.data.landmarks[j], d.landmarks[17 * 136 + j]);
  for (size_t t = 0; t < d.targets; ++t) ASSERT_EQ(s.data.weights[t], d.weights[17 * d.targets + t]);
  // Aligned landmarks live in the 128 frame; the rigid points sit near the template.
  double sum = 0, worst = 0;
  for (size_t i = 0; i < d.count; ++i) {
    for (int j : {36, 39, 42, 45, 30}) {
      const double dx = d.landmarks[i * 136 + 2 * size_t(j)] - d.template_points[2 * size_t(j)];
      const double dy = d.landmarks[i * 136 + 2 * size_t(j) + 1] - d.template_points[2 * size_t(j) + 1];
      sum += std::hypot(dx, dy);
      worst = std::max(worst, std::hypot(dx, dy));
    }
  }
  EXPECT_LT(sum / double(d.count * 5), 5.0) << "eye corners and nose tip sit near the template (pixels)";
  EXPECT_LT(worst, 25.0);
}

TEST(Generator, ShardsMergeToTheSingleRunByteForByte) {
  const Character& c = test::ict();
  Generator g(c, test::kCharacterFile, small_config(53));
  const fs::path whole = test::tmp_dir() / "s_whole.h5";
  g.run(options(whole));
  std::vector<fs::path> shards;
  for (int k = 0; k < 3; ++k) {
    RunOptions o = options(test::tmp_dir() / ("s_" + std::to_string(k) + ".h5"));
    o.shard = k;
    o.shards = 3;
    g.run(o);
    shards.push_back(o.out);
  }
  const fs::path merged = test::tmp_dir() / "s_merged.h5";
  merge_shards({shards[2], shards[0], shards[1]}, merged);
  EXPECT_EQ(read_file(whole), read_file(merged));
  EXPECT_NE(error_of([&] { merge_shards({shards[0], shards[2]}, merged); }).find("are missing"), std::string::npos);
  EXPECT_NE(error_of([&] { merge_shards({shards[0], shards[1]}, merged); }).find("hold"), std::string::npos);
  EXPECT_EQ(read_file(whole), read_file(merged)) << "a failed merge leaves the old output alone";
}

// Whatever a renderer drew before, a frame renders the same, so shards and
// threads agree. The case that failed while the BVH's topology came from a
// renderer's first mesh: the shipped config's sample 1023 (block 20) drawn by
// the worker that began the run at sample 0, and by the one that began shard
// 1/2 of 2,000 at sample 1000: four of that shard's 1,000 images differed.
TEST(Generator, AFrameRendersTheSameWhateverTheRendererDrewFirst) {
  const Character& c = test::ict();
  DatagenConfig cfg = default_datagen_config();
  cfg.count = 2000;
  cfg.landmarks = cfg.face_box = PointSource::Projected;
  cfg.expression.reasonable = kConfigs / "reasonable.yaml";
  Generator g(c, test::kCharacterFile, cfg);
  auto draw = [&](uint64_t i) {
    const Dataset d = g.sample(i).data;
    Weights w;
    for (size_t k = 0; k < d.targets; ++k) {
      if (d.weights[k] > 0) w.emplace_back(k, d.weights[k]);
    }
    return std::pair{w, render::Pose{d.pose[0], d.pose[1], d.pose[2]}};
  };
  auto face = [&](uint64_t block) { return identity_face(c, identity_coefficients(cfg, block, c.identity_modes.size())); };
  const auto [w0, p0] = draw(0);
  const auto [w1000, p1000] = draw(1000);
  const auto [w1023, p1023] = draw(1023);
  render::RenderConfig rc = cfg.render;
  rc.threads = 1;
  render::FaceRenderer run(c, rc), shard(c, rc);
  run.set_face(face(0));
  run.render(w0, p0, 1);
  run.set_face(face(20));
  shard.set_face(face(20));
  shard.render(w1000, p1000, 1);
  for (uint64_t seed : {1, 2, 3}) {
    EXPECT_TRUE(run.render(w1023, p1023, seed).image.rgb == shard.render(w1023, p1023, seed).image.rgb) << "seed " << seed;
  }
}

TEST(Generator, DetectorRunsRecordMissesAndAgreeWithTheMesh) {
  const Character& c = test::ict();
  DatagenConfig cfg = small_config(40, "detector");
  cfg.image_size = cfg.render.width = cfg.render.height = 256;
  Generator g(c, test::kCharacterFile, cfg);
  const fs::path out = test::tmp_dir() / "det.h5";
  const RunReport r = g.run(options(out));
  const Dataset d = read_dataset(out);
  EXPECT_EQ(d.landmark_source, "detector");
  size_t draws = 0;
  for (uint8_t a : d.attempts) {
    ASSERT_GE(a, 1);
    draws += a;
  }
  EXPECT_EQ(draws - d.count, r.failed_attempts);
  double err = 0;
  for (size_t k = 0; k < d.landmarks.size(); k += 2) {
    err += std::hypot(double(d.landmarks[k] - d.landmarks_projected[k]), double(d.landmarks[k + 1] - d.landmarks_projected[k + 1]));
  }
  err /= double(d.count * 68);
  EXPECT_LT(err, 5.0) << "mean detector-vs-projected distance in the 128 frame";
  EXPECT_GT(err, 0.2) << "detector points are not the projected ones";
}

TEST(Generator, CropsAreCutByTheDetectorsAlignmentAndSurviveTheFile) {
  const Character& c = test::ict();
  DatagenConfig cfg = small_config(12, "detector");
  cfg.image_size = cfg.render.width = cfg.render.height = 256;
  cfg.crops = "nose,cheeks";
  cfg.crop_size = 32;
  Generator g(c, test::kCharacterFile, cfg);
  const fs::path out = test::tmp_dir() / "crops.h5";
  g.run(options(out));
  const Dataset d = read_dataset(out);
  ASSERT_EQ(d.crop_names, (std::vector<std::string>{"nose", "cheek_right", "cheek_left"}));
  ASSERT_EQ(d.crop_size, 32);
  ASSERT_EQ(d.crops.size(), 12u * 3 * 32 * 32);
  // Sample 5 again on its own: its image, cut here by its stored detector
  // points, gives the stored crops byte for byte.
  const Generator::Sample s = g.sample(5);
  const face::AlignmentTemplate t = face::make_template(c, cfg.align_size, cfg.align_margin);
  face::Points68 p{};
  for (size_t j = 0; j < 68; ++j) p[j] = landmark(d.image_landmarks, 5, j);
  const face::Similarity sim = face::fit_similarity(p, t.points, t.fit_indices);
  std::vector<uint8_t> nose(32 * 32);
  face::cut_crop(s.image, sim, face::crop_region(face::CropKind::Nose, t), 32, nose.data());
  EXPECT_TRUE(std::equal(nose.begin(), nose.end(), d.crops.begin() + 5 * 3 * 1024));
  // A face, not a flat patch.
  const auto [lo, hi] = std::minmax_element(nose.begin(), nose.end());
  EXPECT_GT(*hi - *lo, 40);
  // Without crops the file has no /crops, as before they existed.
  cfg.crops = "";
  Generator plain(c, test::kCharacterFile, cfg);
  const fs::path out2 = test::tmp_dir() / "nocrops.h5";
  plain.run(options(out2));
  EXPECT_TRUE(read_dataset(out2).crop_names.empty());
  EXPECT_TRUE(read_dataset(out2).crops.empty());
  cfg.crops = "nose,ears";
  EXPECT_NE(error_of([&] { validate(cfg); }).find("'ears'"), std::string::npos);
  cfg.crops = "nose";
  cfg.landmarks = PointSource::Projected;
  EXPECT_NE(error_of([&] { validate(cfg); }).find("landmarks: detector"), std::string::npos);
}

TEST(Generator, GenericIdentityVariationMovesOnlyTheAlignedShape) {
  const Character& c = test::ict();
  DatagenConfig plain = small_config(20);
  DatagenConfig varied = plain;
  varied.identity.generic_scale = 0.05;
  varied.identity.generic_offset = 1.0;
  const fs::path a = test::tmp_dir() / "gen_plain.h5", b = test::tmp_dir() / "gen_varied.h5";
  Generator(c, test::kCharacterFile, plain).run(options(a));
  Generator(c, test::kCharacterFile, varied).run(options(b));
  const Dataset p = read_dataset(a), v = read_dataset(b);
  EXPECT_EQ(p.weights, v.weights);
  EXPECT_EQ(p.pose, v.pose);
  EXPECT_EQ(p.image_landmarks, v.image_landmarks) << "the render is the same; only the aligned shape varies";
  double moved = 0;
  for (size_t k = 0; k < p.landmarks.size(); k += 2) {
    moved += std::hypot(double(p.landmarks[k] - v.landmarks[k]), double(p.landmarks[k + 1] - v.landmarks[k + 1]));
  }
  moved /= double(p.count * 68);
  EXPECT_GT(moved, 0.3);
  EXPECT_LT(moved, 6.0);
  EXPECT_EQ(v.settings.at("generic_scale"), 0.05);
}

TEST(Generator, ResumeRefusesForeignOrCorruptParts) {
  const Character& c = test::ict();
  Generator g(c, test::kCharacterFile, small_config(30));
  const fs::path out = test::tmp_dir() / "r.h5";
  fs::remove_all(out.string() + ".parts");
  fs::create_directories(out.string() + ".parts");
  EXPECT_NE(error_of([&] { g.run(options(out)); }).find("pass --resume"), std::string::npos);
  write_file_atomic(out.string() + ".parts/block-00000001.bin", "garbage");
  RunOptions o = options(out);
  o.resume = true;
  EXPECT_NE(error_of([&] { g.run(o); }).find("corrupt part file"), std::string::npos);
  fs::remove_all(out.string() + ".parts");
}

}  // namespace
}  // namespace fxr::datagen
