// The ray tracer and the face renderer: analytic shading, exact landmarks,
// determinism, and the mouth opening by the amount the mesh says.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/atomic_file.hpp"
#include "core/image.hpp"
#include "core/random.hpp"
#include "render/camera_look.hpp"
#include "render/face_renderer.hpp"
#include "render/ray_tracer.hpp"
#include "render/render_config.hpp"
#include "test_util.hpp"

namespace fxr::render {
namespace {

// The one line load_render_config refuses `yaml` with ("no error" when it loads).
std::string error_for(const std::string& yaml) {
  const auto file = test::tmp_dir() / "render_bad.yaml";
  write_file_atomic(file, yaml);
  return test::error_of([&] { load_render_config(file); });
}

TEST(RenderConfig, JitterAmbientAndGazeOutOfRangeAreNamed) {
  EXPECT_EQ(error_for("randomize: {intensity: 1.5}\n"),
            "render_bad.yaml.randomize.intensity: must be in [0, 1] (a relative jitter)");
  EXPECT_EQ(error_for("randomize: {light_azimuth_deg: -5}\n"),
            "render_bad.yaml.randomize: light_azimuth_deg must be in [0, 180] and light_elevation_deg in [0, 90]");
  EXPECT_EQ(error_for("lighting: {ambient: -0.1}\n"), "render_bad.yaml.lighting.ambient: must be >= 0");
  EXPECT_EQ(error_for("gaze: {max_up_deg: .nan}\n"),
            "render_bad.yaml.gaze: the maximum gaze angles must be in [0, 60] degrees");
  EXPECT_EQ(error_for("lighting: {lights: [{angle_deg: -1}]}\n"),
            "render_bad.yaml.lighting.lights[0].angle_deg: must be in [0, 90]");
  EXPECT_EQ(error_for("randomize: {intensity: 1}\n"), "no error");
}

TEST(RenderConfig, CameraLookOcclusionAndLashRangesAreNamed) {
  EXPECT_EQ(error_for("randomize: {camera: {noise: [-1, 2]}}\n"),
            "render_bad.yaml.randomize.camera.noise: must be [lo, hi] with 0 <= lo <= hi <= 64 (8-bit levels)");
  EXPECT_EQ(error_for("randomize: {camera: {jpeg_quality: [50, 101]}}\n"),
            "render_bad.yaml.randomize.camera.jpeg_quality: must be [lo, hi] with 1 <= lo <= hi <= 100 (100 = no "
            "compression)");
  EXPECT_EQ(error_for("randomize: {camera: {blur: [2, 1]}}\n"),
            "render_bad.yaml.randomize.camera.blur: must be [lo, hi] with 0 <= lo <= hi <= 8 (pixels)");
  EXPECT_EQ(error_for("randomize: {camera: {exposure_stops: -0.5}}\n"),
            "render_bad.yaml.randomize.camera.exposure_stops: must be in [0, 3]");
  EXPECT_NE(error_for("randomize: {camera: {nois: [0, 1]}}\n").find("nois"), std::string::npos) << "a typo is named";
  EXPECT_EQ(error_for("lighting: {occlusion: {samples: -1}}\n"),
            "render_bad.yaml.lighting.occlusion.samples: must be 0-256");
  EXPECT_EQ(error_for("lighting: {occlusion: {distance: 0}}\n"),
            "render_bad.yaml.lighting.occlusion.distance: must be > 0 (metres)");
  EXPECT_EQ(error_for("palette: {lash_opacity: 1.5}\n"), "render_bad.yaml.palette.lash_opacity: must be in [0, 1]");
  EXPECT_EQ(error_for("randomize: {camera: {noise: [0, 5], jpeg_quality: [30, 90]}}\n"), "no error");
}

constexpr double kPi = std::numbers::pi;

struct Mesh {
  std::vector<Vec3> positions, normals, albedo;
  std::vector<float> specular;
  std::vector<Triangle> triangles;
};

// A UV sphere with its pole on +Z (facing the camera), exact vertex normals.
Mesh sphere(float radius, int rings, int segments, float albedo) {
  Mesh m;
  for (int i = 0; i <= rings; ++i) {
    const double th = kPi * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double ph = 2 * kPi * j / segments;
      const Vec3 n(static_cast<float>(std::sin(th) * std::cos(ph)), static_cast<float>(std::sin(th) * std::sin(ph)),
                   static_cast<float>(std::cos(th)));
      m.positions.push_back(radius * n);
      m.normals.push_back(n);
    }
  }
  auto id = [&](int i, int j) { return static_cast<uint32_t>(i * segments + (j % segments)); };
  for (int i = 0; i < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  m.albedo.assign(m.positions.size(), Vec3::Constant(albedo));
  m.specular.assign(m.positions.size(), 0.0f);
  return m;
}

Vec3 pixel(const std::vector<float>& rad, int w, int x, int y) {
  const float* p = rad.data() + (size_t(y) * size_t(w) + size_t(x)) * 3;
  return {p[0], p[1], p[2]};
}

TEST(RayTracer, LambertianSphereHasTheAnalyticRadiance) {
  Mesh m = sphere(0.1f, 256, 512, 0.5f);
  RayTracer rt(m.triangles, m.positions, 2);
  WorkerPool pool(2);
  const int w = 129;  // odd: the centre pixel looks straight at the pole
  const Camera cam = Camera::looking_at(w, w, 20, {0, 0, 1}, {0, 0, 0});
  const Vec3 l = Vec3(std::sin(0.6f), 0.2f, std::cos(0.6f)).normalized();
  Lighting lighting;
  lighting.ambient = 0.1f;
  lighting.lights = {{l, 0.8f, true}};
  lighting.background = Vec3(0.3f, 0.2f, 0.1f);
  std::vector<float> rad;
  rt.render(cam, lighting, {m.normals, m.albedo, m.specular}, pool, rad);

  // Centre pixel: normal (0,0,1), radiance = albedo * (ambient + E cos(theta)).
  const float expected = 0.5f * (0.1f + 0.8f * l.z());
  const Vec3 c = pixel(rad, w, 64, 64);
  EXPECT_NEAR(c.x(), expected, 0.01f * expected);
  EXPECT_EQ(c.x(), c.y());
  // Other pixels on the sphere: intersect the exact sphere, use its normal.
  for (auto [x, y] : {std::pair{40, 64}, {64, 30}, {90, 80}, {50, 50}}) {
    const Eigen::Vector3d o = cam.origin(), d = cam.direction(x, y);
    const double b = o.dot(d), disc = b * b - (o.squaredNorm() - 0.01);
    ASSERT_GT(disc, 0) << x << "," << y;
    const Vec3 n = (o + (-b - std::sqrt(disc)) * d).normalized().cast<float>();
    const float want = 0.5f * (0.1f + 0.8f * std::max(0.0f, n.dot(l)));
    EXPECT_NEAR(pixel(rad, w, x, y).x(), want, 0.01f * want) << x << "," << y;
  }
  EXPECT_EQ(pixel(rad, w, 0, 0), lighting.background);
}

TEST(RayTracer, AHitNamesTheTriangleAndBarycentricsOfThePointItFound) {
  // Embree traces the sphere's triangle pairs as quads: each hit, mapped back
  // to one of the tracer's triangles, is that triangle's point along the ray.
  // Then the same triangles with every pair split apart: each its own quad.
  Mesh m = sphere(0.1f, 32, 64, 0.5f);
  m.triangles.push_back({0, 1, 0});  // an unpaired, degenerate one stays a triangle of its own
  std::vector<Triangle> apart;
  for (size_t k = 0; k < m.triangles.size(); k += 2) apart.push_back(m.triangles[k]);
  for (size_t k = 1; k < m.triangles.size(); k += 2) apart.push_back(m.triangles[k]);
  for (const auto& triangles : {m.triangles, apart}) {
    RayTracer rt(triangles, m.positions, 1);
    ASSERT_EQ(rt.triangles().size(), triangles.size());
    const Camera cam = Camera::looking_at(97, 97, 20, {0.3, 0.4, 0.9}, {0, 0, 0});
    const Eigen::Vector3f o = cam.origin().cast<float>();
    int hits = 0, second = 0;
    for (int y = 0; y < 97; ++y) {
      for (int x = 0; x < 97; ++x) {
        const Eigen::Vector3f d = cam.direction(x, y).cast<float>();
        const auto hit = rt.intersect(o, d);
        if (!hit) continue;
        ++hits;
        second += hit->triangle % 2;
        ASSERT_GE(hit->u, 0.0f);
        ASSERT_GE(hit->v, 0.0f);
        ASSERT_LE(hit->u + hit->v, 1.0f + 1e-6f);
        const Triangle& t = rt.triangles()[hit->triangle];
        const Vec3 p = (1 - hit->u - hit->v) * m.positions[t[0]] + hit->u * m.positions[t[1]] + hit->v * m.positions[t[2]];
        ASSERT_LT((p - (o + hit->t * d)).norm(), 1e-5f) << x << "," << y;  // 10 um; a wrong half is mm off
      }
    }
    EXPECT_GT(hits, 2000);
    EXPECT_GT(second, hits / 4);  // both halves of the quads (or the odd-numbered triangles) are hit
  }
}

TEST(RayTracer, AnOccluderCastsAShadow) {
  Mesh m = sphere(0.1f, 64, 128, 0.5f);
  // A small square between the sphere's pole and a light along +Z, out of the
  // camera's view of the pole because the camera looks from the side.
  const uint32_t base = static_cast<uint32_t>(m.positions.size());
  for (auto [x, y] : {std::pair{-0.02f, -0.02f}, {0.02f, -0.02f}, {0.02f, 0.02f}, {-0.02f, 0.02f}}) {
    m.positions.emplace_back(x, y, 0.3f);
    m.normals.emplace_back(0, 0, 1);
    m.albedo.emplace_back(1, 1, 1);
    m.specular.push_back(0);
  }
  m.triangles.push_back({base, base + 1, base + 2});
  m.triangles.push_back({base, base + 2, base + 3});
  RayTracer rt(m.triangles, m.positions, 1);
  WorkerPool pool(1);
  const Camera cam = Camera::looking_at(65, 65, 20, {0.8, 0, 0.6}, {0, 0, 0.1});
  Lighting lighting;
  lighting.ambient = 0.1f;
  lighting.lights = {{Vec3(0, 0, 1), 0.8f, true}};
  std::vector<float> rad;
  rt.render(cam, lighting, {m.normals, m.albedo, m.specular}, pool, rad);
  // The pole projects to the image centre; it is in the square's shadow.
  const Eigen::Vector2d pole = cam.project({0, 0, 0.1});
  const Vec3 shadowed = pixel(rad, 65, static_cast<int>(std::lround(pole.x())), static_cast<int>(std::lround(pole.y())));
  EXPECT_NEAR(shadowed.x(), 0.5f * 0.1f, 1e-4f);
  lighting.lights[0].shadows = false;
  rt.render(cam, lighting, {m.normals, m.albedo, m.specular}, pool, rad);
  const Vec3 lit = pixel(rad, 65, static_cast<int>(std::lround(pole.x())), static_cast<int>(std::lround(pole.y())));
  EXPECT_GT(lit.x(), 0.4f);
}

TEST(RayTracer, ADiskLightsShadowHasThePenumbraItsSizeCasts) {
  // A floor (z = 0) and a wall along x = 0 standing H tall, seen from straight
  // above (edge-on). A light 45 degrees off the vertical, from +x: the wall's
  // top edge casts the shadow's far edge at x = -H, from 1.41 H away, onto a
  // floor the light meets at 45 degrees, so a disk of angular diameter a blurs
  // it over a * 1.41 H / cos(45) = 2 a H of floor.
  const float H = 0.04f;
  Mesh m;
  m.positions = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}, {0, -1, 0}, {0, 1, 0}, {0, 1, H}, {0, -1, H}};
  m.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}, {0, 0, 1}, {1, 0, 0}, {1, 0, 0}, {1, 0, 0}, {1, 0, 0}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}};
  m.albedo.assign(m.positions.size(), Vec3::Constant(0.5f));
  m.specular.assign(m.positions.size(), 0.0f);
  RayTracer rt(m.triangles, m.positions, 2);
  WorkerPool pool(2);
  const int w = 257;
  const Camera cam = Camera::looking_at(w, w, 20, {0, 0, 1}, {0, 0, 0});
  Lighting lighting;
  lighting.ambient = 0.1f;
  lighting.lights = {{Vec3(std::sqrt(0.5f), 0, std::sqrt(0.5f)), 0.8f, true}};
  // Radiance along the row through the floor's centre, and the floor's x there.
  auto row = [&](float angle) {
    lighting.lights[0].angle = angle;
    std::vector<float> rad;
    rt.render(cam, lighting, {m.normals, m.albedo, m.specular}, pool, rad);
    std::vector<float> out;
    for (int x = 0; x < w; ++x) out.push_back(pixel(rad, w, x, w / 2).x());
    return out;
  };
  auto floor_x = [&](int px) { return float(cam.direction(px, w / 2).x() / -cam.direction(px, w / 2).z()); };
  const float lit = 0.5f * (0.1f + 0.8f * std::sqrt(0.5f)), dark = 0.5f * 0.1f;
  // The floor's extent between the 10% and 90% points of the shadow's far edge
  // (empty, from > to, when no pixel lies between).
  auto edge = [&](const std::vector<float>& r) {
    float from = 1, to = -1;
    for (int x = 0; x < w; ++x) {
      const float fx = floor_x(x), level = (r[size_t(x)] - dark) / (lit - dark);
      if (fx > -2.5f * H && fx < -0.4f * H && level > 0.1f && level < 0.9f) {
        from = std::min(from, fx);
        to = std::max(to, fx);
      }
    }
    return std::pair{from, to};
  };
  const auto hard = row(0), soft = row(0.2f);
  const float px = floor_x(w / 2 + 1) - floor_x(w / 2);
  const auto [h0, h1] = edge(hard);
  EXPECT_LE(std::max(0.0f, h1 - h0), 1.5f * px) << "a point light's edge is a pixel";
  const auto [s0, s1] = edge(soft);
  const float width = 2 * 0.2f * H;  // 16 mm, about 11 pixels
  EXPECT_GT(s1 - s0, 0.5f * width) << s0 << " .. " << s1;
  EXPECT_LT(s1 - s0, 1.2f * width) << s0 << " .. " << s1;
  EXPECT_NEAR(0.5f * (s0 + s1), -H, 2 * px) << "the penumbra centres on the hard edge";
  // Inside the umbra and out in the light, the disk changes nothing.
  for (int x = 0; x < w; ++x) {
    const float fx = floor_x(x);
    if (fx < -H - width || (fx > -H + width && fx < -0.005f) || fx > 0.005f) {
      EXPECT_NEAR(soft[size_t(x)], hard[size_t(x)], 1e-5f) << fx;
    }
  }
  EXPECT_EQ(row(0.2f), soft) << "deterministic";
}

TEST(RayTracer, VertexOcclusionIsTheCoveredShareOfTheHemisphere) {
  // A vertex on the floor looking up (+Z), under a ceiling 1 cm above it that
  // covers all of its view, or only the half x > 0.
  auto ceiling = [](float x_min) {
    Mesh m;
    m.positions = {{0, 0, 0}, {x_min, -5, 0.01f}, {5, -5, 0.01f}, {5, 5, 0.01f}, {x_min, 5, 0.01f}};
    m.normals.assign(m.positions.size(), Vec3(0, 0, 1));
    m.triangles = {{1, 2, 3}, {1, 3, 4}};
    return m;
  };
  WorkerPool pool(2);
  const std::vector<uint32_t> vertex{0};
  auto open = [&](const Mesh& m, int samples, float distance) {
    RayTracer rt(m.triangles, m.positions, 2);
    std::vector<float> out(1);
    rt.vertex_occlusion(m.positions, m.normals, vertex, samples, distance, pool, out);
    return out[0];
  };
  EXPECT_EQ(open(ceiling(-5), 32, 0.1f), 0.0f) << "covered all round";
  EXPECT_EQ(open(ceiling(-5), 32, 0.005f), 1.0f) << "the ceiling lies past the reach";
  // Cosine-weighted directions: half of them lean to x > 0.
  EXPECT_NEAR(open(ceiling(0), 64, 1.0f), 0.5f, 0.08f);
  EXPECT_EQ(open(ceiling(0), 64, 1.0f), open(ceiling(0), 64, 1.0f)) << "deterministic";
}

TEST(RayTracer, SrgbEncodingRoundsTheStandardCurve) {
  EXPECT_EQ(encode_srgb(0.0f), 0);
  EXPECT_EQ(encode_srgb(-1.0f), 0);
  EXPECT_EQ(encode_srgb(1.0f), 255);
  EXPECT_EQ(encode_srgb(7.0f), 255);
  for (int code = 0; code < 256; ++code) {
    const double s = code / 255.0;
    const double lin = s <= 0.04045 ? s / 12.92 : std::pow((s + 0.055) / 1.055, 2.4);
    EXPECT_EQ(encode_srgb(static_cast<float>(lin)), code);
  }
}

class FaceRender : public ::testing::Test {
 protected:
  static RenderConfig config(int size) {
    RenderConfig cfg;
    cfg.width = cfg.height = size;
    return cfg;
  }
  const Character& c = test::ict();
};

TEST_F(FaceRender, LandmarkPixelRayHitsTheLandmarkVertex) {
  FaceRenderer r(c, config(512));
  for (const Pose pose : {Pose{0, 0, 0}, Pose{25, -10, 5}}) {
    r.pose_mesh({});
    const Camera cam = r.camera(pose);
    const Landmarks lm = r.landmarks(cam);
    int checked = 0;
    for (int i = 17; i < 68; ++i) {  // all but the jaw contour (which may sit on a silhouette)
      if (!lm.visible[size_t(i)]) continue;
      // Rays a hundredth of a pixel around the landmark: a ray exactly through a
      // mesh vertex can slip between its triangles, and a vertex on a silhouette
      // (closed lips) has surface on one side only.
      const Vec3 v = r.positions()[lm.vertex[size_t(i)]];
      float best = 1e9f;
      for (auto [dx, dy] : {std::pair{0.01f, 0.0f}, {-0.01f, 0.0f}, {0.0f, 0.01f}, {0.0f, -0.01f}}) {
        const Eigen::Vector3f dir =
            cam.direction(lm.points[size_t(i)].x() + dx, lm.points[size_t(i)].y() + dy).cast<float>();
        const auto hit = r.tracer().intersect(cam.origin().cast<float>(), dir);
        if (hit) best = std::min(best, (cam.origin().cast<float>() + hit->t * dir - v).norm());
      }
      // Lashes may cross in front of an eye landmark: then the hit is nearer.
      if (i >= 36 && i < 48 && best > 1e-4f) continue;
      // 0.01 px at ~1 m with f ~ 1800 px is ~6 micrometres off the vertex.
      EXPECT_LT(best, 1e-4f) << "landmark " << i << " pose yaw " << pose.yaw_deg;
      ++checked;
    }
    EXPECT_GT(checked, 30);
  }
}

TEST_F(FaceRender, SameSeedSameBytesAndThreadCountDoesNotMatter) {
  RenderConfig cfg = config(128);
  cfg.randomize.enabled = true;
  cfg.threads = 2;
  FaceRenderer two(c, cfg);
  cfg.threads = 1;
  FaceRenderer one(c, cfg);
  const Weights w = parse_weights(c, "jawOpen=0.4,eyeBlinkLeft=0.7");
  const Image a = two.render(w, {10, 5, 0}, 5).image;
  EXPECT_EQ(a.rgb, two.render(w, {10, 5, 0}, 5).image.rgb);
  EXPECT_EQ(a.rgb, one.render(w, {10, 5, 0}, 5).image.rgb);
  EXPECT_NE(a.rgb, two.render(w, {10, 5, 0}, 6).image.rgb) << "the seed must change light/skin/background";
  cfg.randomize.enabled = false;
  FaceRenderer fixed(c, cfg);
  EXPECT_EQ(fixed.render(w, {}, 5).image.rgb, fixed.render(w, {}, 6).image.rgb);
}

TEST_F(FaceRender, OcclusionDarkensTheOpenMouthNotTheForeheadInAnyFrameOrder) {
  RenderConfig with = config(192), without = config(192);
  without.occlusion_samples = 0;
  FaceRenderer a(c, with), b(c, without);
  const Weights open = parse_weights(c, "jawOpen=0.7");
  const Frame fa = a.render(open, {}), fb = b.render(open, {});
  auto mean_grey = [](const Image& img, const Eigen::Vector2f& centre, int radius) {
    double sum = 0;
    int n = 0;
    for (int y = int(centre.y()) - radius; y <= int(centre.y()) + radius; ++y) {
      for (int x = int(centre.x()) - radius; x <= int(centre.x()) + radius; ++x) {
        const uint8_t* p = img.at(x, y);
        sum += p[0] + p[1] + p[2];
        ++n;
      }
    }
    return sum / (3.0 * n);
  };
  const auto& lm = fa.landmarks.points;
  const Eigen::Vector2f mouth = 0.5f * (lm[62] + lm[66]);
  const Eigen::Vector2f forehead = 0.5f * (lm[21] + lm[22]) + Eigen::Vector2f(0, -0.6f * (lm[8] - lm[27]).norm() / 3);
  const double mouth_ratio = mean_grey(fa.image, mouth, 2) / mean_grey(fb.image, mouth, 2);
  const double forehead_ratio = mean_grey(fa.image, forehead, 3) / mean_grey(fb.image, forehead, 3);
  EXPECT_LT(mouth_ratio, 0.6) << "the open mouth is a dark cavity";
  EXPECT_GT(forehead_ratio, 0.85) << "open skin keeps its light";
  EXPECT_LE(forehead_ratio, 1.0);
  // A renderer that drew another face and frame first shades this one alike.
  FaceRenderer c2(c, with);
  c2.set_face(identity_face(c, std::vector<double>(c.identity_modes.size(), 1.0)));
  c2.render(parse_weights(c, "mouthSmileLeft=1"), {10, 0, 0});
  c2.set_face(c.neutral);
  EXPECT_EQ(c2.render(open, {}).image.rgb, fa.image.rgb);
}

TEST_F(FaceRender, LashesAreStrandsDarkAtTheLidAndSeenThrough) {
  RenderConfig dense = config(192), half = config(192), none = config(192);
  half.lash_opacity = 0.5;
  none.lash_opacity = 0.0;
  FaceRenderer a(c, dense), h(c, half), b(c, none);
  const Frame fa = a.render({}, {}), fh = h.render({}, {}), fb = b.render({}, {});
  // Just above the upper lid (landmarks 37, 38, 43, 44), where ICT's lashes root,
  // and two pixels higher, where only their sparse tips pass.
  auto grey_at = [&](const Frame& f, int dy) {
    double sum = 0;
    for (int i : {37, 38, 43, 44}) {
      const auto& p = fa.landmarks.points[size_t(i)];
      const uint8_t* px = f.image.at(int(std::lround(p.x())), int(std::lround(p.y())) - dy);
      sum += px[0] + px[1] + px[2];
    }
    return sum;
  };
  EXPECT_GT(grey_at(fb, 1), 1.3 * grey_at(fa, 1)) << "the lashes' roots darken the lid line";
  EXPECT_GT(grey_at(fh, 1), grey_at(fa, 1)) << "half the strands, less dark";
  EXPECT_LT(grey_at(fh, 1), grey_at(fb, 1));
  EXPECT_LT(std::abs(grey_at(fb, 3) - grey_at(fa, 3)), 0.05 * grey_at(fb, 3)) << "their tips barely show";
  EXPECT_EQ(fa.landmarks.points, fb.landmarks.points) << "lashes never moved the landmarks";

  // The strands' cover: 1 off the lashes; on them below 1, denser at the root
  // than at the tips, and the upper lid's denser than the lower.
  const std::vector<float> cover = a.cover();
  const Appearance look = compute_appearance(c);
  std::array<float, 2> most{0, 0}, least{1, 1};  // [0] lower lids, [1] upper
  for (size_t v = 0; v < cover.size(); ++v) {
    if (look.material[v] != Material::Lashes) {
      ASSERT_EQ(cover[v], 1.0f) << v;
      continue;
    }
    ASSERT_GE(cover[v], 0.0f);
    ASSERT_LT(cover[v], 1.0f);
    const Eyeball& eye = c.neutral[v].x() > 0 ? c.eyes[0] : c.eyes[1];
    // Above the eye's centre only upper lashes reach, 9 mm below it only lower ones.
    const float above = c.neutral[v].y() - eye.centre.y();
    if (above < 0.002f && above > -0.009f) continue;
    const size_t upper = above > 0 ? 1 : 0;
    most[upper] = std::max(most[upper], cover[v]);
    least[upper] = std::min(least[upper], cover[v]);
  }
  EXPECT_GT(most[1], 2.0f * least[1]) << "upper lashes: dense roots, sparse tips";
  EXPECT_GT(most[1], 1.5f * most[0]) << "the lower lashes are sparser";
  EXPECT_EQ(h.cover()[c.find_part("eyelashes_left")->first], 0.5f * cover[c.find_part("eyelashes_left")->first]);
}

TEST(CameraLook, NoiseBlurAndJpegActAsACameraAndRepeatBySeed) {
  Image board(64, 64);
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) std::fill_n(board.at(x, y), 3, ((x / 8 + y / 8) % 2) ? 190 : 60);
  }
  Image same = board;
  apply_camera_look(same, CameraLook{}, 1);
  EXPECT_EQ(same.rgb, board.rgb) << "the default look changes nothing";

  CameraLook noisy;
  noisy.noise_sigma = 4;
  Image n1 = board, n2 = board, n3 = board;
  apply_camera_look(n1, noisy, 1);
  apply_camera_look(n2, noisy, 1);
  apply_camera_look(n3, noisy, 2);
  EXPECT_EQ(n1.rgb, n2.rgb);
  EXPECT_NE(n1.rgb, n3.rgb);
  double sum = 0, sq = 0;
  for (size_t i = 0; i < board.rgb.size(); ++i) {
    const double d = double(n1.rgb[i]) - double(board.rgb[i]);
    sum += d;
    sq += d * d;
  }
  const double mean = sum / double(board.rgb.size()), sd = std::sqrt(sq / double(board.rgb.size()) - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.2);
  EXPECT_NEAR(sd, 4.0, 0.4);

  auto variance = [](const Image& img) {
    double s = 0, s2 = 0;
    for (uint8_t v : img.rgb) {
      s += v;
      s2 += double(v) * v;
    }
    const double m = s / double(img.rgb.size());
    return s2 / double(img.rgb.size()) - m * m;
  };
  CameraLook soft;
  soft.blur_sigma = 1.5;
  Image blurred = board;
  apply_camera_look(blurred, soft, 1);
  EXPECT_LT(variance(blurred), 0.85 * variance(board)) << "blur softens the edges";

  CameraLook compressed;
  compressed.jpeg_quality = 30;
  Image jpeg = board;
  apply_camera_look(jpeg, compressed, 1);
  EXPECT_NE(jpeg.rgb, board.rgb);
  double err = 0;
  for (size_t i = 0; i < board.rgb.size(); ++i) err += std::abs(double(jpeg.rgb[i]) - double(board.rgb[i]));
  EXPECT_LT(err / double(board.rgb.size()), 8.0) << "compressed, still the same picture";
}

TEST(CameraLook, BackdropIsFlatWithoutShapesAndShowsItsShapes) {
  Backdrop flat;
  flat.base = Vec3(0.2f, 0.3f, 0.4f);
  EXPECT_EQ(flat.at(0.3f, 0.7f), flat.base);
  Backdrop shaped = flat;
  shaped.shapes.push_back({0.5f, 0.5f, 0.2f, 0.2f, false, Vec3(1, 0, 0)});
  EXPECT_EQ(shaped.at(0.5f, 0.5f), Vec3(1, 0, 0));
  EXPECT_EQ(shaped.at(0.9f, 0.9f), flat.base);
  Rng r1(7), r2(7);
  const Backdrop d1 = draw_backdrop(flat.base, 6, r1), d2 = draw_backdrop(flat.base, 6, r2);
  ASSERT_EQ(d1.shapes.size(), 6u);
  EXPECT_EQ(d1.at(0.1f, 0.2f), d2.at(0.1f, 0.2f));
  Rng r3(7);
  EXPECT_TRUE(draw_backdrop(flat.base, 0, r3).shapes.empty());
}

TEST(TextureMap, BilinearBetweenTexelCentresAndRepeating) {
  // A normal map's bytes read as [-1, 1]: 0 -> -1, 255 -> 1.
  const TextureMap t = TextureMap::build(2, 1, false, {0, 0, 0, 255, 255, 0});
  auto near = [](const Vec3& a, const Vec3& b) { return (a - b).norm() < 1e-5f; };
  EXPECT_TRUE(near(t.sample({0.25f, 0.5f}), Vec3(-1, -1, -1)));  // texel 0's centre
  EXPECT_TRUE(near(t.sample({0.75f, 0.5f}), Vec3(1, 1, -1)));    // texel 1's
  EXPECT_TRUE(near(t.sample({0.5f, 0.5f}), Vec3(0, 0, -1)));
  EXPECT_TRUE(near(t.sample({1.25f, 0.5f}), t.sample({0.25f, 0.5f})));  // repeats
  EXPECT_TRUE(near(t.sample({0.0f, 0.5f}), Vec3(0, 0, -1)));           // the edge blends with the far side
  // A base colour's are sRGB.
  const TextureMap srgb = TextureMap::build(1, 1, true, {255, 0, 188});
  EXPECT_TRUE(near(srgb.sample({0.3f, 0.9f}), Vec3(1, 0, decode_srgb(188))));
  // Mip levels: a 4 x 2 checker of 0 / 255 averages to 128 one level up, and
  // a pixel covering two texels reads halfway between the two levels.
  std::vector<uint8_t> checker;
  for (int k = 0; k < 8; ++k) checker.insert(checker.end(), 3, static_cast<uint8_t>(((k % 4) + k / 4) % 2 ? 255 : 0));
  const TextureMap m = TextureMap::build(4, 2, false, checker);
  ASSERT_EQ(m.levels.size(), 3u);  // 4 x 2, 2 x 1, 1 x 1
  EXPECT_EQ(m.levels[1].width, 2);
  EXPECT_EQ(m.levels[1].height, 1);
  EXPECT_EQ(m.levels[1].rgb[0], 128);
  const Eigen::Vector2f centre(0.125f, 0.25f);  // texel (0, 0): 0 -> -1
  EXPECT_TRUE(near(m.sample(centre, 0), Vec3::Constant(-1)));
  EXPECT_NEAR(m.sample(centre, 1)[0], 128 / 127.5f - 1, 1e-5f);
  EXPECT_NEAR(m.sample(centre, 0.5f)[0], 0.5f * (-1 + 128 / 127.5f - 1), 1e-5f);
  EXPECT_NEAR(m.sample(centre, 40)[0], m.levels[2].rgb[0] / 127.5f - 1, 1e-5f);  // beyond the last: the last
  EXPECT_NEAR(decode_srgb(188), 0.5f, 0.005f);
  EXPECT_NEAR(decode_srgb(255), 1.0f, 1e-6f);
  EXPECT_NEAR(decode_srgb(encode_srgb(0.2f)), 0.2f, 0.004f);
}

TEST_F(FaceRender, TexturesColourTheirPartAndNormalMapsBendItsShading) {
  // The face part red on the subject's right (u < 0.5), blue on the left.
  const std::string halves = test::halves_png(64, 64, {200, 40, 40}, {40, 40, 200});
  const Character t = test::textured_ict(halves);
  const Character flat = test::textured_ict(halves, test::halves_png(8, 8, {128, 128, 255}, {128, 128, 255}));
  const Character tilted = test::textured_ict(halves, test::halves_png(8, 8, {218, 128, 218}, {218, 128, 218}));
  FaceRenderer plain(c, config(256)), textured(t, config(256)), flat_r(flat, config(256)), tilted_r(tilted, config(256));
  const Frame p = plain.render({}, {}), f = textured.render({}, {});
  // A cheek: halfway between the jaw contour and the nose's wing.
  auto cheek = [](const Frame& fr, int a, int b) {
    const Eigen::Vector2f m = 0.5f * (fr.landmarks.points[size_t(a)] + fr.landmarks.points[size_t(b)]);
    const uint8_t* px = fr.image.at(int(std::lround(m.x())), int(std::lround(m.y())));
    return std::array<int, 3>{px[0], px[1], px[2]};
  };
  const auto right = cheek(f, 3, 31), left = cheek(f, 13, 35);  // the subject's right is the image's left
  EXPECT_GT(right[0], right[2] + 60) << "the subject's right cheek is red";
  EXPECT_GT(left[2], left[0] + 60) << "the subject's left cheek is blue";
  for (const auto& skin : {cheek(p, 3, 31), cheek(p, 13, 35)}) EXPECT_GT(skin[0], skin[2]) << "untextured: skin on both";
  // A flat normal map changes nothing; one tilted 45 degrees changes the shading, not the colours' order.
  const Frame fl = flat_r.render({}, {}), ti = tilted_r.render({}, {});
  int worst = 0;
  double moved = 0;
  for (size_t i = 0; i < f.image.rgb.size(); ++i) {
    worst = std::max(worst, std::abs(int(fl.image.rgb[i]) - int(f.image.rgb[i])));
    moved += std::abs(int(ti.image.rgb[i]) - int(f.image.rgb[i]));
  }
  EXPECT_LE(worst, 2);
  EXPECT_GT(moved / double(f.image.rgb.size()), 1.0);
  EXPECT_GT(cheek(ti, 13, 35)[2], cheek(ti, 13, 35)[0] + 30);
  // Same inputs, same bytes.
  EXPECT_EQ(textured.render({}, {}).image.rgb, f.image.rgb);
}

TEST_F(FaceRender, WeightZeroRendersTheNeutralAndOnlyHelpersAreHidden) {
  FaceRenderer r(c, config(96));
  const size_t jaw = *c.find_target("jawOpen");
  r.pose_mesh({{jaw, 0.0f}});
  EXPECT_EQ(r.positions(), c.neutral);
  EXPECT_EQ(r.render({{jaw, 0.0f}}, {}).image.rgb, r.render({}, {}).image.rgb);
  for (const auto& t : r.tracer().triangles()) {
    for (uint32_t v : t) {
      const std::string& part = c.part_of(v).name;
      ASSERT_TRUE(part.find("occlusion") == std::string::npos && part.find("blend") == std::string::npos &&
                  part.find("lacrimal") == std::string::npos)
          << part;
    }
  }
}

TEST_F(FaceRender, MouthOpensByTheAmountTheMeshSays) {
  const int size = 512;
  FaceRenderer r(c, config(size));
  const RenderConfig cfg = config(size);
  // Independent pinhole maths for a frontal head: camera on +Z at the face centre.
  Eigen::Vector3d face_centre = Eigen::Vector3d::Zero();
  for (uint32_t v : c.landmarks) face_centre += c.neutral[v].cast<double>();
  face_centre /= 68;
  const Eigen::Vector3d eye = face_centre + Eigen::Vector3d(0, 0, cfg.distance);
  const double f = size / 2.0 / std::tan(cfg.fov_y_deg / 2 * kPi / 180);
  auto project = [&](const Vec3& pf) {
    const Eigen::Vector3d p = pf.cast<double>();
    const double depth = eye.z() - p.z();
    return Eigen::Vector2d(255.5 + f * (p.x() - eye.x()) / depth, 255.5 - f * (p.y() - eye.y()) / depth);
  };
  auto mesh_point = [&](size_t target, int landmark) {
    const uint32_t v = c.landmarks[size_t(landmark)];
    Vec3 p = c.neutral[v];
    const auto& t = c.targets[target];
    for (size_t i = 0; i < t.indices.size(); ++i) {
      if (t.indices[i] == v) p += t.deltas[i];
    }
    return p;
  };
  double gaps[3];
  const char* names[3] = {"", "jawOpen", "mouthSmileLeft"};
  for (int k = 0; k < 3; ++k) {
    const Weights w = k ? parse_weights(c, std::string(names[k]) + "=1") : Weights{};
    const Frame frame = r.render(w, {});
    const auto& lm = frame.landmarks;
    ASSERT_TRUE(lm.visible[62] && lm.visible[66]);
    gaps[k] = (lm.points[66] - lm.points[62]).norm();
    if (k) {
      const size_t t = *c.find_target(names[k]);
      const double want = (project(mesh_point(t, 66)) - project(mesh_point(t, 62))).norm();
      EXPECT_NEAR(gaps[k], want, 0.01) << names[k];
    }
    if (k == 1) {
      // And the image shows it: between the lips it is dark (mouth interior).
      const Eigen::Vector2f mid = 0.5f * (lm.points[62] + lm.points[66]);
      const uint8_t* px = frame.image.at(static_cast<int>(std::lround(mid.x())), static_cast<int>(std::lround(mid.y())));
      EXPECT_LT(px[0] + px[1] + px[2], 3 * 90) << "mouth interior should be dark";
    }
  }
  EXPECT_LT(gaps[0], 3.0) << "lips closed at rest";
  EXPECT_GT(gaps[1], gaps[0] + 25.0) << "jawOpen opens the mouth by tens of pixels at 512";
  EXPECT_LT(gaps[2], 6.0) << "a smile does not open the mouth";
  // The smiling corner (54, subject's left = image right) moves out and up.
  const Landmarks rest = r.render({}, {}).landmarks;
  const Landmarks smile = r.render(parse_weights(c, "mouthSmileLeft=1"), {}).landmarks;
  EXPECT_GT(smile.points[54].x(), rest.points[54].x() + 3);
  EXPECT_LT(smile.points[54].y(), rest.points[54].y() - 3);
  EXPECT_NEAR(smile.points[48].x(), rest.points[48].x(), 2.0) << "the other corner stays";
}

TEST_F(FaceRender, GazeTurnsTheEyeballRigidly) {
  FaceRenderer r(c, config(64));
  const VertexRange* sclera = c.find_part("sclera_left");
  const Vec3 centre = c.eyes[0].centre;
  uint32_t apex = sclera->first;
  for (uint32_t v = sclera->first; v < sclera->first + sclera->count; ++v) {
    if ((c.neutral[v] - centre).norm() > (c.neutral[apex] - centre).norm()) apex = v;
  }
  const Vec3 before = c.neutral[apex] - centre;
  r.pose_mesh(parse_weights(c, "eyeLookOutLeft=1"));
  const Vec3 after = r.positions()[apex] - centre;
  EXPECT_NEAR(after.norm(), before.norm(), 1e-6f) << "rigid";
  const double angle = std::acos(std::clamp(double(before.normalized().dot(after.normalized())), -1.0, 1.0)) * 180 / kPi;
  EXPECT_NEAR(angle, 30.0, 0.01) << "default max_horizontal_deg";
  EXPECT_GT(after.x(), before.x()) << "the left eye looks out towards +X";
  EXPECT_EQ(r.positions()[c.find_part("sclera_right")->first], c.neutral[c.find_part("sclera_right")->first]);
  r.pose_mesh(parse_weights(c, "eyeLookUpRight=1"));
  const VertexRange* right = c.find_part("sclera_right");
  float max_up = 0;
  for (uint32_t v = right->first; v < right->first + right->count; ++v) {
    max_up = std::max(max_up, r.positions()[v].y() - c.neutral[v].y());
  }
  EXPECT_GT(max_up, 0.003f) << "the front of the eye rises";
}

TEST_F(FaceRender, TurnedAwayJawContourFollowsTheSilhouette) {
  FaceRenderer r(c, config(512));
  const Frame f = r.render({}, {40, 0, 0});
  const Camera cam = r.camera({40, 0, 0});
  const Eigen::Vector3f o = cam.origin().cast<float>();
  int on_silhouette = 0;
  for (int i = 11; i <= 15; ++i) {  // far side: the subject's left jaw
    ASSERT_TRUE(f.landmarks.visible[size_t(i)]) << i;
    const Eigen::Vector2f p = f.landmarks.points[size_t(i)];
    const auto at = r.tracer().intersect(o, cam.direction(p.x(), p.y()).cast<float>());
    const auto beyond = r.tracer().intersect(o, cam.direction(p.x() + 3, p.y()).cast<float>());
    ASSERT_TRUE(at) << i;
    if (!beyond || beyond->t > at->t + 0.015f) ++on_silhouette;
  }
  EXPECT_GE(on_silhouette, 4) << "contour points must sit on the outline, not inside the cheek";
  // The near side keeps mesh vertices (ICT landmark or its substitute).
  for (int i = 0; i <= 7; ++i) {
    EXPECT_TRUE(f.landmarks.vertex[size_t(i)] == c.landmarks[size_t(i)] ||
                f.landmarks.vertex[size_t(i)] == c.jaw_right_substitutes[size_t(i)])
        << i;
  }
}

}  // namespace
}  // namespace fxr::render
