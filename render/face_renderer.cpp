#include "render/face_renderer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <unordered_set>
#include <utility>

#include "core/error.hpp"
#include "core/random.hpp"

namespace fxr::render {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

std::vector<Triangle> drawn_triangles(const Character& c, const Appearance& a) {
  std::vector<Triangle> out;
  for (const auto& t : c.triangles) {
    const bool hidden = a.material[t[0]] == Material::Hidden || a.material[t[1]] == Material::Hidden ||
                        a.material[t[2]] == Material::Hidden;
    if (!hidden) out.push_back(t);
  }
  return out;
}

Vec3 light_direction(double azimuth_deg, double elevation_deg) {
  const double az = azimuth_deg * kDeg, el = elevation_deg * kDeg;
  return Vec3(static_cast<float>(std::sin(az) * std::cos(el)), static_cast<float>(std::sin(el)),
              static_cast<float>(std::cos(az) * std::cos(el)));
}

}  // namespace

FaceRenderer::FaceRenderer(const Character& character, const RenderConfig& config)
    : character_(character),
      config_(config),
      appearance_(compute_appearance(character)),
      pool_(config.threads),
      tracer_(drawn_triangles(character, appearance_), character.neutral, config.threads) {
  const size_t n = character.vertex_count();
  adopt_face(character.neutral, character.eyes, character.head_centre);

  // CSR adjacency so vertex normals are a parallel gather, not a racy scatter.
  const auto& tris = tracer_.triangles();
  std::vector<uint32_t> count(n + 1, 0);
  for (const auto& t : tris) for (uint32_t v : t) ++count[v + 1];
  for (size_t i = 0; i < n; ++i) count[i + 1] += count[i];
  adjacency_offsets_ = count;
  adjacency_.resize(tris.size() * 3);
  for (uint32_t k = 0; k < tris.size(); ++k) {
    for (uint32_t v : tris[k]) adjacency_[count[v]++] = k;
  }

  const char* eye_parts[2][2] = {{"sclera_left", "iris_left"}, {"sclera_right", "iris_right"}};
  for (size_t s = 0; s < 2; ++s) {
    for (const char* name : eye_parts[s]) {
      if (const VertexRange* r = character.find_part(name)) {
        for (uint32_t v = r->first; v < r->first + r->count; ++v) eye_vertices_[s].push_back(v);
      }
    }
  }
  for (size_t i = 0; i < 8; ++i) {
    const auto k = character.find_target(kEyeLookNames[i / 4][i % 4]);
    gaze_targets_[i] = k ? static_cast<int>(*k) : -1;
  }
  for (const auto& t : tracer_.triangles()) {
    lash_triangle_.push_back(appearance_.material[t[0]] == Material::Lashes ? 1 : 0);
  }
  lash_cover_ = lash_cover(character, appearance_);
  for (size_t v = 0; v < lash_cover_.size(); ++v) {
    if (appearance_.material[v] == Material::Lashes) lash_cover_[v] *= static_cast<float>(config_.lash_opacity);
  }
  albedo_skin_ = config_.palette[Material::Skin];
  albedo_ = vertex_albedo(appearance_, config_.palette);
  specular_ = vertex_specular(appearance_, config_.palette);
  load_textures();
  tint_textured(Vec3::Ones());
}

void FaceRenderer::load_textures() {
  const Character& c = character_;
  std::vector<int> used(c.textures.size(), 0);  // 1 base colour, 2 normal map
  for (const VertexRange& p : c.parts) {
    if (p.base_color_texture >= 0) used[size_t(p.base_color_texture)] |= 1;
    if (p.normal_texture >= 0) used[size_t(p.normal_texture)] |= 2;
  }
  if (std::all_of(used.begin(), used.end(), [](int u) { return u == 0; })) return;
  if (used.size() > size_t(std::numeric_limits<int16_t>::max())) throw Error("character: too many textures");
  // A texture one part's colour and another's normals is kept twice (read two ways).
  std::vector<std::array<int16_t, 2>> slot(c.textures.size(), {int16_t(-1), int16_t(-1)});
  for (size_t i = 0; i < c.textures.size(); ++i) {
    for (int kind = 0; kind < 2; ++kind) {
      if (!(used[i] & (1 << kind))) continue;
      Image img = decode_texture(c.textures[i].bytes, "character " + c.identity + ", texture " + std::to_string(i) + " (" +
                                                        c.textures[i].mime + ", " +
                                                        std::to_string(c.textures[i].bytes.size()) + " bytes)");
      slot[i][size_t(kind)] = static_cast<int16_t>(textures_.size());
      textures_.push_back(TextureMap::build(img.width, img.height, kind == 0, std::move(img.rgb)));
    }
  }
  // Per drawn triangle, from the part its first vertex is in.
  for (const Triangle& t : tracer_.triangles()) {
    const VertexRange& p = c.part_of(t[0]);
    base_texture_.push_back(p.base_color_texture >= 0 ? slot[size_t(p.base_color_texture)][0] : int16_t(-1));
    normal_texture_.push_back(p.normal_texture >= 0 ? slot[size_t(p.normal_texture)][1] : int16_t(-1));
  }
}

void FaceRenderer::tint_textured(const Vec3& tint) {
  // A textured part's colour is its texture's times the sample's skin tone
  // against the configured one (1 without randomisation).
  for (const VertexRange& p : character_.parts) {
    if (p.base_color_texture < 0) continue;
    std::fill_n(albedo_.begin() + p.first, p.count, tint);
  }
}

std::vector<float> FaceRenderer::occlusion_of(std::span<const uint32_t> vertices, const Weights& weights) {
  // Of the character's own face, whatever face is set: every renderer of a
  // character then shades alike, in whatever order its frames come.
  std::vector<Vec3> face = std::exchange(neutral_, character_.neutral);
  const std::array<Eyeball, 2> eyes = std::exchange(eyes_, character_.eyes);
  pose_mesh(weights);
  std::vector<float> part(vertices.size()), open(character_.vertex_count(), 1.0f);
  tracer_.vertex_occlusion(positions_, normals_, vertices, config_.occlusion_samples,
                           static_cast<float>(config_.occlusion_distance), pool_, part);
  for (size_t j = 0; j < vertices.size(); ++j) open[vertices[j]] = part[j];
  neutral_ = std::move(face);
  eyes_ = eyes;
  return open;
}

void FaceRenderer::build_occlusion(const Weights& weights) {
  // Occlusion is not linear in the weights, but each target darkens or opens a
  // region of its own (a fold, the mouth, the lids over the eyes): the sum of
  // each target's change at weight 1 reads the folds of a frame without
  // tracing its occlusion rays, so datagen keeps its speed. Each target's
  // change is traced the first time a frame uses it: a renderer of neutral
  // faces (the landmark placement) traces the neutral alone.
  if (ambient_base_.empty()) {
    // The eyes keep all of it: the iris is an inner shell behind the clear
    // cornea, and its occlusion would be the eyeball's own. So do ICT's eye
    // sockets and the skin within 8 mm of an eyeball: shaded, the lids beside
    // the eyeball turned into dark corners the iris finder took for the iris
    // (gaze r in and out through dlib 0.53 -> 0.25, scripts/bench.sh eyes).
    const size_t n = character_.vertex_count();
    std::vector<uint8_t> keep(n, 0);
    for (const VertexRange& p : character_.parts) {
      if (p.name.starts_with("eye_socket")) std::fill_n(keep.begin() + p.first, p.count, 1);
    }
    for (uint32_t v = 0; v < n; ++v) {
      for (const Eyeball& e : character_.eyes) {
        if ((character_.neutral[v] - e.centre).norm() < e.radius + 0.008f) keep[v] = 1;
      }
    }
    for (uint32_t v = 0; v < n; ++v) {
      const Material m = appearance_.material[v];
      if (!keep[v] && m != Material::Sclera && m != Material::Iris && m != Material::Pupil &&
          m != Material::Lashes && m != Material::Hidden) {
        occlusion_shaded_.push_back(v);
      }
    }
    ambient_base_ = occlusion_of(occlusion_shaded_, {});
    ambient_delta_.assign(character_.targets.size(), {});
    delta_traced_.assign(character_.targets.size(), 0);
  }
  // A target changes the occlusion near what it moves: only the shaded
  // vertices in the kReach grid cells around a vertex it moves by more than
  // kMoved (1-2 cm from it) are traced again; the rest keep the neutral's value.
  constexpr float kMoved = 1e-3f, kReach = 0.01f;
  auto cell = [&](const Vec3& p) {
    const Eigen::Vector3i c = (p / kReach).array().floor().cast<int>();
    return (uint64_t(uint32_t(c.x() + 4096)) << 26) ^ (uint64_t(uint32_t(c.y() + 4096)) << 13) ^
           uint64_t(uint32_t(c.z() + 4096));
  };
  for (const auto& [k, w] : weights) {
    if (w == 0 || delta_traced_[k]) continue;
    delta_traced_[k] = 1;
    const SparseTarget& t = character_.targets[k];
    std::unordered_set<uint64_t> near;
    for (size_t i = 0; i < t.indices.size(); ++i) {
      if (t.deltas[i].norm() < kMoved) continue;
      const Vec3& p = character_.neutral[t.indices[i]];
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) near.insert(cell(p + kReach * Vec3(float(dx), float(dy), float(dz))));
    }
    std::vector<uint32_t> region;
    for (uint32_t v : occlusion_shaded_) {
      if (near.contains(cell(character_.neutral[v]))) region.push_back(v);
    }
    if (region.empty()) continue;
    const std::vector<float> open = occlusion_of(region, {{k, 1.0f}});
    for (uint32_t v : region) {
      const float d = open[v] - ambient_base_[v];
      if (std::abs(d) > 0.02f) ambient_delta_[k].push_back({v, d});
    }
  }
}

void FaceRenderer::update_ambient(const Weights& weights) {
  if (config_.occlusion_samples <= 0) return;
  ambient_ = ambient_base_;
  for (const auto& [k, w] : weights) {
    for (const auto& [v, d] : ambient_delta_[k]) ambient_[v] += static_cast<float>(w) * d;
  }
  for (float& a : ambient_) a = std::clamp(a, 0.0f, 1.0f);
}

void FaceRenderer::set_face(std::vector<Vec3> neutral) {
  FXR_CHECK(neutral.size() == character_.vertex_count());
  const auto eyes = fit_eyes(character_, neutral);
  adopt_face(std::move(neutral), eyes, head_centre_of(eyes));
}

void FaceRenderer::adopt_face(std::vector<Vec3> neutral, const std::array<Eyeball, 2>& eyes, const Vec3& head_centre) {
  neutral_ = std::move(neutral);
  eyes_ = eyes;
  head_centre_ = head_centre;
  // The camera aims at the centroid of the 68 landmark vertices.
  face_centre_ = Vec3::Zero();
  for (uint32_t v : character_.landmarks) face_centre_ += neutral_[v];
  face_centre_ /= static_cast<float>(kNumLandmarks);
}

void FaceRenderer::rotate_eyes(const Weights& weights) {
  std::array<double, 8> g{};
  for (const auto& [k, w] : weights) {
    for (size_t i = 0; i < 8; ++i) {
      if (gaze_targets_[i] == static_cast<int>(k)) g[i] = w;
    }
  }
  const GazeSpec& spec = config_.gaze;
  for (size_t s = 0; s < 2; ++s) {
    const double in = g[s * 4], out = g[s * 4 + 1], up = g[s * 4 + 2], down = g[s * 4 + 3];
    if (out == 0 && in == 0 && up == 0 && down == 0) continue;
    // Outward is +X for the left eye and -X for the right; up is a negative turn about +X.
    const double side = s == 0 ? 1.0 : -1.0;
    const double yaw = side * spec.max_horizontal_deg * (out - in) * kDeg;
    const double pitch = -(spec.max_up_deg * up - spec.max_down_deg * down) * kDeg;
    const Eigen::Matrix3f r = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix()
                                  .cast<float>();
    const Vec3 c = eyes_[s].centre;
    for (uint32_t v : eye_vertices_[s]) positions_[v] = r * (positions_[v] - c) + c;
  }
}

void FaceRenderer::update_normals() {
  const auto& tris = tracer_.triangles();
  face_normals_.resize(tris.size());
  normals_.resize(positions_.size());
  constexpr size_t kChunk = 8192;
  pool_.parallel_for((tris.size() + kChunk - 1) / kChunk, [&](size_t c) {
    for (size_t k = c * kChunk; k < std::min(tris.size(), (c + 1) * kChunk); ++k) {
      const Triangle& t = tris[k];
      face_normals_[k] = (positions_[t[1]] - positions_[t[0]]).cross(positions_[t[2]] - positions_[t[0]]);
    }
  });
  pool_.parallel_for((positions_.size() + kChunk - 1) / kChunk, [&](size_t c) {
    for (size_t v = c * kChunk; v < std::min(positions_.size(), (c + 1) * kChunk); ++v) {
      Vec3 n = Vec3::Zero();
      for (uint32_t i = adjacency_offsets_[v]; i < adjacency_offsets_[v + 1]; ++i) n += face_normals_[adjacency_[i]];
      const float len = n.norm();
      normals_[v] = len > 0 ? Vec3(n / len) : Vec3(0, 0, 1);
    }
  });
}

void FaceRenderer::pose_mesh(const Weights& weights, bool with_normals) {
  deform(character_, neutral_, weights, positions_);
  rotate_eyes(weights);
  if (with_normals) update_normals();
  tracer_.set_positions(positions_);
}

Landmarks FaceRenderer::project_landmarks(const Weights& weights, const Pose& pose) {
  pose_mesh(weights, false);  // visibility needs the BVH, shading does not happen
  return landmarks(camera(pose));
}

Camera FaceRenderer::camera(const Pose& pose) const {
  const Eigen::Vector3d target = (face_centre_ + config_.target_offset).cast<double>();
  const Eigen::Vector3d eye = target + Eigen::Vector3d(0, 0, config_.distance);
  const int ss = config_.supersample;
  const Camera world = Camera::looking_at(config_.width * ss, config_.height * ss, config_.fov_y_deg, eye, target);
  return world.in_frame(pose_transform(pose, head_centre_.cast<double>()));
}

std::optional<Hit> FaceRenderer::first_opaque_hit(const Eigen::Vector3f& origin,
                                                  const Eigen::Vector3f& dir) const {
  // Lashes are thin strips a detector sees through: skip them.
  float t_near = 0.0f;
  for (int i = 0; i < 16; ++i) {
    const auto hit = tracer_.intersect(origin, dir, t_near);
    if (!hit || !lash_triangle_[hit->triangle]) return hit;
    t_near = hit->t + 1e-5f;
  }
  return std::nullopt;
}

bool FaceRenderer::visible(const Eigen::Vector3f& origin, const Vec3& p) const {
  const Eigen::Vector3f d = p - origin;
  const float dist = d.norm();
  const auto hit = first_opaque_hit(origin, d / dist);
  // Half a millimetre of slack: the point's own triangles must not hide it.
  return !hit || hit->t >= dist - 5e-4f;
}

Landmarks FaceRenderer::landmarks(const Camera& cam) const {
  Landmarks out;
  const Eigen::Vector3f origin = cam.origin().cast<float>();
  auto project = [&](const Vec3& p) { return cam.project(p.cast<double>()); };
  // The face's vertical axis in the image (nose bridge -> chin) tells which way
  // is "outward" for each side of the jaw contour.
  const Eigen::Vector2d top = project(positions_[character_.landmarks[27]]);
  const Eigen::Vector2d chin = project(positions_[character_.landmarks[8]]);
  const Eigen::Vector2d axis = (chin - top).normalized();
  auto outward_offset = [&](const Eigen::Vector2d& p) {
    const Eigen::Vector2d r = p - top;
    return r.x() * axis.y() - r.y() * axis.x();  // signed distance from the axis
  };

  for (size_t i = 0; i < kNumLandmarks; ++i) {
    uint32_t v = character_.landmarks[i];
    Vec3 p = positions_[v];
    bool vis = visible(origin, p);
    const bool jaw = i <= 16 && i != 8;
    if (jaw) {
      // The contour is the face's outline: of the ICT landmark and its
      // substitute (the jaw line further back, which becomes the outline on the
      // side turned towards the camera) take the visible one lying further out.
      const uint32_t sub = i <= 7 ? character_.jaw_right_substitutes[i] : character_.jaw_left_substitutes[i - 9];
      if (sub != v && visible(origin, positions_[sub])) {
        const double side = i <= 7 ? -1.0 : 1.0;  // subject's right is image left when frontal
        const double o_orig = side * outward_offset(project(p)), o_sub = side * outward_offset(project(positions_[sub]));
        if (!vis || o_sub > o_orig) {
          v = sub;
          p = positions_[sub];
          vis = true;
        }
      }
      if (!vis) {
        // Side turned away: both hidden behind the cheek. Walk outward along the
        // image from the hidden point to the silhouette (a miss or a depth jump)
        // and put the contour point on the last surface point before it.
        const Eigen::Vector2d start = project(p);
        const double side = outward_offset(start) >= 0 ? 1.0 : -1.0;
        const Eigen::Vector2d step = side * Eigen::Vector2d(axis.y(), -axis.x()) * 0.5;
        std::optional<Hit> last;
        Vec3 last_point = p;
        for (int k = 0; k < cam.width(); ++k) {
          const Eigen::Vector2d q = start + double(k) * step;
          const Eigen::Vector3f dir = cam.direction(q.x(), q.y()).cast<float>();
          const auto hit = first_opaque_hit(origin, dir);
          if (!hit || (last && hit->t > last->t + 0.015f)) break;
          last = hit;
          last_point = origin + hit->t * dir;
        }
        if (last) {
          const Triangle& t = tracer_.triangles()[last->triangle];
          v = t[0];
          for (uint32_t u : t) {
            if ((positions_[u] - last_point).norm() < (positions_[v] - last_point).norm()) v = u;
          }
          p = last_point;
          vis = true;
        }
      }
    }
    // Supersampled cameras have ss x the pixels; map back to output pixels
    // (centre of output pixel j = centre of the ss x ss block).
    const double ss = config_.supersample;
    const Eigen::Vector2d q = project(p);
    out.points[i] = Eigen::Vector2f(static_cast<float>((q.x() + 0.5) / ss - 0.5),
                                    static_cast<float>((q.y() + 0.5) / ss - 0.5));
    out.visible[i] = vis ? 1 : 0;
    out.vertex[i] = v;
  }
  return out;
}

FaceRenderer::Scene FaceRenderer::scene_for(uint64_t seed) const {
  Scene s;
  s.lighting.ambient = config_.ambient;
  s.lighting.background = config_.background;
  s.skin = config_.palette[Material::Skin];
  const RandomizeSpec& r = config_.randomize;
  Rng rng(seed, 0x5CE9E);
  for (const LightSpec& l : config_.lights) {
    double az = l.azimuth_deg, el = l.elevation_deg, in = l.intensity;
    if (r.enabled) {
      az += rng.uniform(-r.light_azimuth_deg, r.light_azimuth_deg);
      el += rng.uniform(-r.light_elevation_deg, r.light_elevation_deg);
      in *= rng.uniform(1 - r.intensity, 1 + r.intensity);
    }
    s.lighting.lights.push_back({light_direction(az, el), static_cast<float>(in), l.shadows,
                                 static_cast<float>(l.angle_deg * kDeg)});
  }
  if (r.enabled) {
    s.lighting.ambient *= static_cast<float>(rng.uniform(1 - r.intensity, 1 + r.intensity));
    if (r.skin_tone) {
      const float t = static_cast<float>(rng.uniform());
      s.skin = (1 - t) * config_.palette[Material::Skin] + t * config_.skin_dark;
    }
    if (r.background) {
      const float grey = static_cast<float>(rng.uniform(0.02, 0.6));
      const Vec3 tint(static_cast<float>(rng.uniform(0.85, 1.15)), 1.0f, static_cast<float>(rng.uniform(0.85, 1.15)));
      s.lighting.background = (grey * tint).cwiseMin(1.0f);
    }
    // Drawn after everything above, so a seed's light, skin and background
    // stay what they were before the camera had a look of its own.
    if (r.camera.enabled) {
      s.look = draw_camera_look(r.camera, rng);
      Backdrop b = draw_backdrop(s.lighting.background, r.camera.backdrop_shapes, rng);
      s.lighting.clutter = std::move(b.shapes);
      s.lighting.gradient = b.gradient;
    }
  }
  return s;
}

SceneState FaceRenderer::prepare(const Weights& weights, const Pose& pose, uint64_t seed) {
  // Built on the first picture, not in the constructor: landmark-only users
  // (projected datasets, retargeting without a preview) never pay for it.
  if (config_.occlusion_samples > 0) build_occlusion(weights);
  pose_mesh(weights);
  update_ambient(weights);
  const Camera cam = camera(pose);
  const Scene scene = scene_for(seed);
  if (scene.skin != albedo_skin_) {
    // Skin tone changed: painted lips and brows keep their colour, skin follows.
    Palette p = config_.palette;
    p[Material::Skin] = scene.skin;
    p[Material::Lips] = config_.palette[Material::Lips].cwiseProduct(
        scene.skin.cwiseQuotient(config_.palette[Material::Skin]));
    albedo_ = vertex_albedo(appearance_, p);
    tint_textured(scene.skin.cwiseQuotient(config_.palette[Material::Skin]));
    albedo_skin_ = scene.skin;
  }
  // Lights are fixed to the world; the head turns, so express them in its frame.
  Lighting lighting = scene.lighting;
  const Eigen::Matrix3f model_from_world =
      pose_rotation(pose).transpose().cast<float>();
  for (Light& l : lighting.lights) l.direction = model_from_world * l.direction;
  const Camera plain(config_.width, config_.height, config_.fov_y_deg, cam.world_from_camera());
  return {plain, std::move(lighting), landmarks(cam), scene.look, seed};
}

std::vector<uint8_t> FaceRenderer::hidden_vertices() const {
  std::vector<uint8_t> h(character_.vertex_count(), 0);
  for (size_t v = 0; v < h.size(); ++v) h[v] = appearance_.material[v] == Material::Hidden ? 1 : 0;
  return h;
}

Frame FaceRenderer::render(const Weights& weights, const Pose& pose, uint64_t seed) {
  SceneState state = prepare(weights, pose, seed);
  const Surface surface{normals_,       albedo_,         specular_,  ambient_,  lash_triangle_,
                        lash_cover_,    base_texture_,   normal_texture_,
                        character_.uvs, positions_,      textures_};
  tracer_.render(camera(pose), state.lighting, surface, pool_, radiance_);
  // Exposure and white balance act on the light, before the sRGB curve.

  if (state.look.gain != Vec3::Ones()) {
    for (size_t p = 0; p < radiance_.size(); p += 3) {
      for (size_t ch = 0; ch < 3; ++ch) radiance_[p + ch] *= state.look.gain[static_cast<int>(ch)];
    }
  }
  Frame f;
  f.image = Image(config_.width, config_.height);
  const int ss = config_.supersample, big_w = config_.width * ss;
  const float norm = 1.0f / static_cast<float>(ss * ss);
  const size_t row_floats = size_t(config_.width) * 3;
  pool_.parallel_for(size_t(config_.height), [&](size_t y) {
    uint8_t* dst = f.image.at(0, static_cast<int>(y));
    if (ss == 1) {
      encode_srgb(std::span<const float>(radiance_.data() + y * row_floats, row_floats), dst);
      return;
    }
    std::vector<float> row(row_floats, 0.0f);  // box filter of the ss x ss block
    for (int sy = 0; sy < ss; ++sy) {
      const float* src = radiance_.data() + (y * size_t(ss) + size_t(sy)) * size_t(big_w) * 3;
      for (size_t x = 0; x < size_t(config_.width); ++x) {
        for (int sx = 0; sx < ss; ++sx) {
          for (size_t ch = 0; ch < 3; ++ch) row[x * 3 + ch] += norm * src[(x * size_t(ss) + size_t(sx)) * 3 + ch];
        }
      }
    }
    encode_srgb(row, dst);
  });
  apply_camera_look(f.image, state.look, seed);
  f.landmarks = std::move(state.landmarks);
  return f;
}

std::string landmarks_json(const Frame& f, const Character& c, const Weights& w, const Pose& pose, uint64_t seed,
                           const std::string& image_name) {
  nlohmann::json j;
  j["image"] = image_name;
  j["width"] = f.image.width;
  j["height"] = f.image.height;
  j["pose"] = {pose.yaw_deg, pose.pitch_deg, pose.roll_deg};
  j["seed"] = seed;
  nlohmann::json weights = nlohmann::json::object();
  for (const auto& [k, v] : w) weights[c.targets[k].name] = v;
  j["weights"] = weights;
  j["convention"] = "pixels; the centre of pixel (i, j) is at (i, j)";
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    j["landmarks"].push_back({f.landmarks.points[i].x(), f.landmarks.points[i].y()});
    j["visible"].push_back(f.landmarks.visible[i] != 0);
    j["vertex"].push_back(f.landmarks.vertex[i]);
  }
  return j.dump(2) + "\n";
}

}  // namespace fxr::render
