#include "rig/landmarks.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <optional>

#include "core/appearance.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "render/face_renderer.hpp"

namespace fxr::rig {
namespace {

using render::Pose;

constexpr int kSize = 512;  // the detector's points are ~0.5 mm apart at this size
constexpr float kEyeRadius = 0.012f;  // a human eyeball's, for eyes found from the lids

// Vertices a landmark may sit on: the skin (lips and brows are painted skin).
std::vector<uint32_t> skin_vertices(const Character& c) {
  const Appearance a = compute_appearance(c);
  std::vector<uint32_t> out;
  for (uint32_t v = 0; v < c.vertex_count(); ++v) {
    const Material m = a.material[v];
    if (m == Material::Skin || m == Material::Lips || m == Material::Brow) out.push_back(v);
  }
  return out;
}

uint32_t nearest(const Character& c, const std::vector<uint32_t>& among, const Vec3& p) {
  uint32_t best = among.at(0);
  float d = 1e30f;
  for (const uint32_t v : among) {
    const float e = (c.neutral[v] - p).squaredNorm();
    if (e < d) {
      d = e;
      best = v;
    }
  }
  return best;
}

float median(std::vector<float> x) {
  if (x.empty()) return 0;
  std::nth_element(x.begin(), x.begin() + static_cast<long>(x.size() / 2), x.end());
  return x[x.size() / 2];
}

Vec3 median3(const std::vector<Vec3>& p) {
  std::vector<float> c[3];
  for (const auto& q : p) for (int k = 0; k < 3; ++k) c[k].push_back(q[k]);
  return {median(c[0]), median(c[1]), median(c[2])};
}

// Before any landmark exists the renderer frames the face by a stand-in: the
// nose tip (the skin's most forward point near the midline) with a brow and a
// chin point above and below it to tell which way is up.
void stand_in_landmarks(Character& c, const std::vector<uint32_t>& skin) {
  uint32_t tip = skin.at(0);
  for (const uint32_t v : skin) {
    if (std::abs(c.neutral[v].x()) < 0.01f && c.neutral[v].z() > c.neutral[tip].z()) tip = v;
  }
  const Vec3 t = c.neutral[tip];
  c.landmarks.fill(tip);
  c.landmarks[27] = nearest(c, skin, t + Vec3(0, 0.04f, -0.02f));
  c.landmarks[8] = nearest(c, skin, t + Vec3(0, -0.08f, -0.02f));
  c.jaw_left_substitutes.fill(tip);
  c.jaw_right_substitutes.fill(tip);
}

struct Views {
  std::array<std::vector<Vec3>, kNumLandmarks> hits, right_sub, left_sub;
  int rendered = 0, found = 0;
};

// Renders the neutral face at each pose, runs dlib, casts its points back.
Views cast_views(const Character& c, const face::LandmarkPredictor& predictor, unsigned threads, bool painted,
                 const std::vector<double>& pitches) {
  render::RenderConfig cfg;
  cfg.width = cfg.height = kSize;
  cfg.threads = threads;
  if (!painted) {
    cfg.palette[Material::Lips] = cfg.palette[Material::Skin];
    cfg.palette[Material::Brow] = cfg.palette[Material::Skin];
  }
  render::FaceRenderer renderer(c, cfg);
  face::FaceDetector detector;
  Views out;
  for (const double yaw : {-25.0, -18.0, -10.0, 0.0, 10.0, 18.0, 25.0}) {
    for (const double pitch : pitches) {
      const Pose pose{yaw, pitch, 0};
      const render::Frame f = renderer.render({}, pose);
      ++out.rendered;
      const auto box = detector.detect(f.image);
      if (!box) continue;
      ++out.found;
      const face::Points68 pts = predictor.predict(f.image, *box);
      const render::Camera cam = renderer.camera(pose);
      const Eigen::Vector3f origin = cam.origin().cast<float>();
      auto cast = [&](const Eigen::Vector2f& q, Vec3& p) {
        const Eigen::Vector3f dir = cam.direction(q.x(), q.y()).cast<float>();
        const auto hit = renderer.first_opaque_hit(origin, dir);
        if (hit) p = origin + hit->t * dir;  // the model frame: the neutral mesh
        return hit.has_value();
      };
      for (size_t i = 0; i < kNumLandmarks; ++i) {
        // A contour point dlib puts just off the outline: the nearest surface
        // point towards the nose.
        Vec3 p;
        bool hit = cast(pts[i], p);
        const Eigen::Vector2f in = (pts[30] - pts[i]).normalized();
        for (int k = 1; !hit && k <= 20; ++k) hit = cast(pts[i] + static_cast<float>(k) * in, p);
        if (!hit) continue;
        const bool jaw = i <= 16 && i != 8;
        // The contour from the frontal views; each side's substitutes from
        // the views that turn it towards the camera (yaw > 0 shows the
        // subject's right cheek, points 0-7).
        if (!jaw || std::abs(yaw) <= 10) out.hits[i].push_back(p);
        if (jaw && i <= 7 && yaw >= 18) out.right_sub[i].push_back(p);
        if (jaw && i >= 9 && yaw <= -18) out.left_sub[i].push_back(p);
      }
    }
  }
  return out;
}

}  // namespace

Placement place_landmarks(Character& c, const face::LandmarkPredictor& predictor, unsigned threads) {
  const std::vector<uint32_t> skin = skin_vertices(c);
  if (skin.empty()) throw Error("the character has no skin to place landmarks on");
  const bool has_eyes = c.find_part("sclera_left") && c.find_part("sclera_right");
  stand_in_landmarks(c, skin);
  if (!has_eyes) {
    // Eyes somewhere behind the face so the renderer has a pivot; the lids replace them below.
    c.eyes[0] = {c.neutral[c.landmarks[30]] + Vec3(0.032f, 0.03f, -0.03f), kEyeRadius};
    c.eyes[1] = {c.neutral[c.landmarks[30]] + Vec3(-0.032f, 0.03f, -0.03f), kEyeRadius};
    c.head_centre = head_centre_of(c.eyes);
  }
  Placement out;
  for (const bool painted : {false, true}) {
    // The first pass only has to paint the lips and brows: one row of views.
    const Views v = cast_views(c, predictor, threads, painted,
                               painted ? std::vector<double>{-8.0, 0.0, 8.0} : std::vector<double>{0.0});
    out.views = v.rendered;
    out.faces = v.found;
    if (v.found < (painted ? 3 : 2)) {
      throw Error("dlib finds the face in " + std::to_string(v.found) + " of " + std::to_string(v.rendered) +
                  " renders of the neutral head (" + std::string(painted ? "painted" : "plain") +
                  "): is it a human face looking along +Z? Place the points with --landmarks FILE.json");
    }
    // A face is near mirror-symmetric about x = 0 (the import centres it):
    // each point pools its own hits with its mirror point's, mirrored, so
    // the pair comes out symmetric (as far as the mesh's vertices allow) and
    // twice as steady.
    const auto& mirror = mirror_points();
    auto flip = [](Vec3 p) { return Vec3(-p.x(), p.y(), p.z()); };
    for (size_t i = 0; i < kNumLandmarks; ++i) {
      const auto& own = v.hits[i];
      const auto& other = v.hits[size_t(mirror[i])];
      if (own.empty() && other.empty()) throw Error("landmark " + std::to_string(i) + ": no view's ray hit the face");
      std::vector<Vec3> pooled = own;
      for (const auto& p : other) pooled.push_back(flip(p));
      const Vec3 at = median3(pooled);
      const uint32_t vert = nearest(c, skin, at);
      std::vector<float> d;
      for (const auto& p : pooled) d.push_back(1000.0f * (p - at).norm());
      out.points[i] = {vert, median(d), static_cast<int>(own.size())};
      c.landmarks[i] = vert;
    }
    for (size_t i = 0; i < 8; ++i) {
      // Right point i mirrors left point 16 - i (substitute 7 - i).
      std::vector<Vec3> r = v.right_sub[i];
      for (const auto& p : v.left_sub[16 - i]) r.push_back(flip(p));
      if (r.empty()) {
        c.jaw_right_substitutes[i] = c.landmarks[i];
        c.jaw_left_substitutes[7 - i] = c.landmarks[16 - i];
        continue;
      }
      const Vec3 at = median3(r);
      c.jaw_right_substitutes[i] = nearest(c, skin, at);
      c.jaw_left_substitutes[7 - i] = nearest(c, skin, flip(at));
    }
    if (!has_eyes) {
      // Each eyeball's front a little behind the lids' centre.
      for (int s = 0; s < 2; ++s) {
        Vec3 lids = Vec3::Zero();
        for (int i = 0; i < 6; ++i) lids += c.neutral[c.landmarks[size_t((s == 0 ? 42 : 36) + i)]];
        c.eyes[size_t(s)] = {lids / 6.0f - Vec3(0, 0, kEyeRadius + 0.002f), kEyeRadius};
      }
      c.head_centre = head_centre_of(c.eyes);
      out.eyes_from_lids = true;
    }
  }
  out.eye_corners_mm = 1000.0f * (c.neutral[c.landmarks[45]] - c.neutral[c.landmarks[36]]).norm();
  if (out.eye_corners_mm < 60 || out.eye_corners_mm > 140) {
    throw Error("the outer eye corners are " + std::to_string(static_cast<int>(out.eye_corners_mm)) +
                " mm apart (a human's: 85-105): the head is not at a human's size in metres");
  }
  c.validate();
  return out;
}

int apply_landmark_overrides(Character& c, const std::filesystem::path& file) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(read_file(file));
  } catch (const nlohmann::json::exception& e) {
    throw Error(file.string() + ": not JSON (" + std::string(e.what()) + ")");
  }
  if (!j.is_object()) throw Error(file.string() + ": expected an object with \"landmarks\"");
  int n = 0;
  auto apply = [&](const char* key, uint32_t* ids, size_t count) {
    if (!j.contains(key)) return;
    if (!j[key].is_object()) throw Error(file.string() + ": \"" + key + "\": expected {\"index\": vertex id}");
    for (const auto& [k, v] : j[key].items()) {
      size_t i = 0;
      try {
        size_t used = 0;
        i = std::stoul(k, &used);
        if (used != k.size()) throw std::invalid_argument(k);
      } catch (const std::exception&) {
        throw Error(file.string() + ": \"" + key + "\": '" + k + "' is not an index");
      }
      if (i >= count) throw Error(file.string() + ": \"" + key + "\": index " + k + " is not below " + std::to_string(count));
      if (!v.is_number_unsigned() || v.get<uint64_t>() >= c.vertex_count()) {
        throw Error(file.string() + ": \"" + key + "\": " + k + ": expected a vertex id below " +
                    std::to_string(c.vertex_count()));
      }
      ids[i] = v.get<uint32_t>();
      ++n;
    }
  };
  for (const auto& [k, v] : j.items()) {
    if (k != "landmarks" && k != "jaw_right_substitutes" && k != "jaw_left_substitutes") {
      throw Error(file.string() + ": unknown key '" + k + "' (landmarks, jaw_right_substitutes, jaw_left_substitutes)");
    }
  }
  apply("landmarks", c.landmarks.data(), c.landmarks.size());
  apply("jaw_right_substitutes", c.jaw_right_substitutes.data(), 8);
  apply("jaw_left_substitutes", c.jaw_left_substitutes.data(), 8);
  return n;
}

Image landmark_preview(const Character& c, const face::LandmarkPredictor& predictor, int size, unsigned threads) {
  render::RenderConfig cfg;
  cfg.width = cfg.height = size;
  cfg.threads = threads;
  render::FaceRenderer renderer(c, cfg);
  face::FaceDetector detector;
  Image out(3 * size, size);
  int x0 = 0;
  for (const double yaw : {-25.0, 0.0, 25.0}) {
    render::Frame f = renderer.render({}, Pose{yaw, 0, 0});
    const Image plain = f.image;
    const int r = std::max(1, size / 200);
    if (const auto box = detector.detect(plain)) {
      const face::Points68 pts = predictor.predict(plain, *box);
      draw_points(f.image, pts, {60, 120, 255}, r);
    }
    draw_points(f.image, f.landmarks.points, f.landmarks.visible, r);
    for (int y = 0; y < size; ++y) std::copy_n(f.image.at(0, y), size_t(size) * 3, out.at(x0, y));
    x0 += size;
  }
  return out;
}

}  // namespace fxr::rig
