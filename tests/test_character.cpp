// The character model: weights, deformation, sphere fit, ICT facts.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/appearance.hpp"
#include "core/error.hpp"
#include "core/ict_import.hpp"
#include "core/random.hpp"
#include "test_util.hpp"

namespace fxr {
namespace {

// A tetrahedron with two targets: enough to check the algebra exactly.
Character tetrahedron() {
  Character c;
  c.neutral = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  c.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  c.parts = {{"face", 0, 4}};
  c.targets = {{"jawOpen", {1, 3}, {{0, -0.5f, 0}, {0, 0, 0.25f}}},
               {"mouthSmileLeft", {2}, {{0.125f, 0, 0}}}};
  return c;
}

TEST(Weights, ParsesNamesAndValues) {
  const Character c = tetrahedron();
  const Weights w = parse_weights(c, "jawOpen=0.8,mouthSmileLeft=0.5");
  ASSERT_EQ(w.size(), 2u);
  EXPECT_EQ(w[0].first, 0u);
  EXPECT_FLOAT_EQ(w[0].second, 0.8f);
  EXPECT_EQ(w[1].first, 1u);
  EXPECT_FLOAT_EQ(w[1].second, 0.5f);
  EXPECT_TRUE(parse_weights(c, "").empty());
  EXPECT_EQ(parse_weights(c, "jawOpen=0.1,jawOpen=0.2").size(), 1u) << "a repeat replaces";
}

TEST(Weights, RejectsUnknownNamesRangeAndGarbage) {
  const Character c = tetrahedron();
  auto message = [&](const char* text) { return test::error_of([&] { parse_weights(c, text); }); };
  EXPECT_EQ(message("jawOpn=0.5"), "--weights: unknown blendshape 'jawOpn'");
  EXPECT_EQ(message("jawOpen=1.5"), "--weights: jawOpen=1.5 is outside [0,1]");
  EXPECT_EQ(message("jawOpen=-0.1"), "--weights: jawOpen=-0.1 is outside [0,1]");
  EXPECT_EQ(message("jawOpen=abc"), "--weights: 'abc' for jawOpen is not a number");
  EXPECT_EQ(message("jawOpen"), "--weights: 'jawOpen' is not NAME=VALUE");
  EXPECT_EQ(message("jawOpen=nan"), "--weights: 'nan' for jawOpen is not a number");
}

TEST(Weights, AModelsNamesMapToTheCharactersTargetsOrTheFirstMissingOneIsNamed) {
  const Character c = tetrahedron();
  EXPECT_EQ(target_indices(c, {"mouthSmileLeft", "jawOpen"}), (std::vector<size_t>{1, 0}));
  EXPECT_TRUE(target_indices(c, {}).empty());
  EXPECT_EQ(test::error_of([&] { target_indices(c, {"jawOpen", "browDownLeft", "eyeWideLeft"}); }),
            "the model's blendshape 'browDownLeft' is not in the character (" + c.identity +
                "): model and character must share one blendshape set");
}

TEST(Deform, ZeroWeightIsExactlyNeutralAndWeightsAreLinear) {
  const Character c = tetrahedron();
  std::vector<Vec3> p;
  deform(c, {{0, 0.0f}, {1, 0.0f}}, p);
  EXPECT_EQ(p, c.neutral);
  deform(c, {{0, 0.5f}, {1, 1.0f}}, p);
  EXPECT_EQ(p[0], c.neutral[0]);
  EXPECT_EQ(p[1], Vec3(1, -0.25f, 0));
  EXPECT_EQ(p[2], Vec3(0.125f, 1, 0));
  EXPECT_EQ(p[3], Vec3(0, 0, 1.125f));
}

TEST(Deform, IctWeightZeroReproducesTheNeutralMeshBitForBit) {
  const Character& c = test::ict();
  std::vector<Weights> cases;
  Weights all;
  for (size_t k = 0; k < c.targets.size(); ++k) all.emplace_back(k, 0.0f);
  std::vector<Vec3> p;
  deform(c, all, p);
  EXPECT_EQ(p, c.neutral);
  // And the one active target moves exactly its own vertices.
  const size_t jaw = *c.find_target("jawOpen");
  deform(c, {{jaw, 1.0f}}, p);
  size_t moved = 0;
  for (size_t v = 0; v < p.size(); ++v) moved += p[v] != c.neutral[v];
  EXPECT_EQ(moved, c.targets[jaw].indices.size());
}

TEST(SphereFit, RecoversCentreAndRadius) {
  Rng r(3);
  std::vector<Vec3> pts;
  const Vec3 centre(0.031f, 0.036f, 0.08f);
  for (int i = 0; i < 500; ++i) {
    Vec3 d(static_cast<float>(r.normal()), static_cast<float>(r.normal()), static_cast<float>(r.normal()));
    pts.push_back(centre + 0.0125f * d.normalized());
  }
  const Eyeball e = fit_sphere(pts);
  EXPECT_NEAR((e.centre - centre).norm(), 0.0f, 1e-6f);
  EXPECT_NEAR(e.radius, 0.0125f, 1e-6f);
}

TEST(Normals, PointOutwardOnATetrahedron) {
  const Character c = tetrahedron();
  const auto n = vertex_normals(c.neutral, c.triangles);
  const Vec3 centroid(0.25f, 0.25f, 0.25f);
  for (size_t v = 0; v < n.size(); ++v) {
    EXPECT_NEAR(n[v].norm(), 1.0f, 1e-6f);
    EXPECT_GT(n[v].dot(c.neutral[v] - centroid), 0.0f) << "vertex " << v;
  }
}

TEST(Ict, NamesAreArkitStyle) {
  EXPECT_EQ(arkit_name("eyeBlink_L"), "eyeBlinkLeft");
  EXPECT_EQ(arkit_name("browInnerUp_R"), "browInnerUpRight");
  EXPECT_EQ(arkit_name("jawOpen"), "jawOpen");
  const Character& c = test::ict();
  ASSERT_EQ(c.targets.size(), 53u);
  for (const char* n : {"eyeBlinkLeft", "eyeBlinkRight", "browInnerUpLeft", "browInnerUpRight",
                        "cheekPuffLeft", "cheekPuffRight", "jawOpen", "mouthClose", "noseSneerRight"}) {
    EXPECT_TRUE(c.find_target(n)) << n;
  }
  for (const auto& t : c.targets) EXPECT_EQ(t.name.find('_'), std::string::npos) << t.name;
}

TEST(Ict, RigFactsComeFromTheIctFiles) {
  const Character& c = test::ict();
  EXPECT_EQ(c.vertex_count(), 26719u);
  // The 26,384 polygons are 25,836 quads and 548 triangles.
  EXPECT_EQ(c.triangles.size(), 25836u * 2 + 548u);
  EXPECT_EQ(c.landmarks[0], 1225u);
  EXPECT_EQ(c.landmarks[30], 4857u);  // nose tip
  EXPECT_EQ(c.landmarks[67], 5966u);
  EXPECT_EQ(c.jaw_right_substitutes[0], 1278u);
  EXPECT_EQ(c.jaw_left_substitutes[7], 3496u);
  ASSERT_TRUE(c.find_part("iris_left"));
  EXPECT_EQ(c.find_part("iris_left")->first, 22221u);
  EXPECT_EQ(c.find_part("eyelashes_right")->count, 684u);
  // Eyeballs: left at +X, radius about 12 mm... the fitted shell is ~15 mm.
  EXPECT_GT(c.eyes[0].centre.x(), 0.02f);
  EXPECT_LT(c.eyes[1].centre.x(), -0.02f);
  EXPECT_NEAR(c.eyes[0].radius, 0.0158f, 0.001f);
  EXPECT_NEAR(c.eyes[0].centre.x(), -c.eyes[1].centre.x(), 1e-5f) << "ICT is symmetric";
}

TEST(Ict, AppearancePaintsLipsBrowsPupilsAndHidesHelpers) {
  const Character& c = test::ict();
  const Appearance a = compute_appearance(c);
  // Landmark 51 (top of the upper lip) and 57 (bottom of the lower lip) are on the lips.
  EXPECT_EQ(a.material[c.landmarks[51]], Material::Lips);
  EXPECT_EQ(a.material[c.landmarks[57]], Material::Lips);
  EXPECT_EQ(a.material[c.landmarks[30]], Material::Skin);  // nose tip
  size_t brow = 0, pupil = 0;
  for (auto m : a.material) {
    brow += m == Material::Brow;
    pupil += m == Material::Pupil;
  }
  EXPECT_GT(brow, 100u);
  EXPECT_GT(pupil, 20u);
  for (const char* helper : {"eye_occlusion_left", "eye_blend_right", "lacrimal_fluid_left"}) {
    const VertexRange* r = c.find_part(helper);
    for (uint32_t v = r->first; v < r->first + r->count; ++v) {
      ASSERT_EQ(a.material[v], Material::Hidden) << helper;
    }
  }
}

TEST(Identity, SpecsParseAndBadOnesNameTheProblem) {
  EXPECT_EQ(parse_identity("neutral").kind, IdentitySpec::Kind::Neutral);
  EXPECT_EQ(parse_identity("7").mode, 7);
  EXPECT_EQ(parse_identity("random:12").seed, 12u);
  EXPECT_EQ(parse_identity("faces/me.json").kind, IdentitySpec::Kind::File);
  EXPECT_THROW(parse_identity("100"), Error);
  EXPECT_THROW(parse_identity("random:x"), Error);
  EXPECT_THROW(parse_identity("somebody"), Error);
  const auto a = identity_coefficients(parse_identity("random:5", 0.5));
  const auto b = identity_coefficients(parse_identity("random:5", 0.5));
  const auto d = identity_coefficients(parse_identity("random:6", 0.5));
  ASSERT_EQ(a.size(), 100u);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, d);
  double var = 0;
  for (double x : a) var += x * x;
  EXPECT_NEAR(std::sqrt(var / 100), 0.5, 0.15);
}

}  // namespace
}  // namespace fxr
