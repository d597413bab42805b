#pragma once
// Renders a Character at (blendshape weights, head pose) into an 8-bit RGB image
// plus the 68 exactly projected landmarks. One instance reuses its BVH, buffers
// and threads across frames: only active targets are applied and the BVH is
// refitted, never rebuilt.
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/appearance.hpp"
#include "core/character.hpp"
#include "core/image.hpp"
#include "core/parallel.hpp"
#include "render/camera.hpp"
#include "render/ray_tracer.hpp"
#include "render/render_config.hpp"

namespace fxr::render {

struct Landmarks {
  std::array<Eigen::Vector2f, kNumLandmarks> points{};  // pixels, see camera.hpp
  std::array<uint8_t, kNumLandmarks> visible{};         // ray-cast from the camera
  // Vertex used: the ICT landmark, its jaw substitute, or (jaw points on the side
  // turned away, placed on the silhouette) the vertex nearest that surface point.
  std::array<uint32_t, kNumLandmarks> vertex{};
};

struct Frame {
  Image image;
  Landmarks landmarks;
};

// Everything a frame is made of, for another renderer to draw the same
// picture (the Blender backend): the posed mesh is FaceRenderer::positions(),
// in the model frame, as are the camera and the lights.
struct SceneState {
  Camera camera;       // at the configured size (no supersampling)
  Lighting lighting;   // lights in the model frame
  Landmarks landmarks;
  CameraLook look;     // applied to the finished image (apply_camera_look)
  uint64_t seed = 0;   // the frame's, for the look's noise
};

// Not thread-safe (every call poses the shared mesh): one per thread.
class FaceRenderer {
 public:
  // Requires: `character` outlives the renderer (it is kept by reference).
  // `config` is copied as given (load_render_config validates it). Throws
  // fxr::Error when Embree fails.
  FaceRenderer(const Character& character, const RenderConfig& config);

  // The seed only matters when config.randomize.enabled. Requires: weight
  // indices < character.targets.size() (else std::out_of_range). Ensures: a
  // config.width x config.height image that depends only on (weights, pose, seed)
  // and the face set, not on earlier frames.
  Frame render(const Weights& weights, const Pose& pose, uint64_t seed = 0);

  // Poses the mesh for a frame without drawing it; albedo() then holds the
  // frame's per-vertex colours (skin tone included).
  SceneState prepare(const Weights& weights, const Pose& pose, uint64_t seed = 0);
  const std::vector<Vec3>& albedo() const { return albedo_; }
  // Per vertex, the share of a pixel it covers: below 1 on the lashes (their
  // strands, times palette.lash_opacity), 1 elsewhere.
  const std::vector<float>& cover() const { return lash_cover_; }
  // Vertices of triangles that are not drawn (ICT's transparent eye helpers):
  // one flag per vertex.
  std::vector<uint8_t> hidden_vertices() const;
  const RenderConfig& config() const { return config_; }

  // Only the landmarks (no image): deform, refit, project. Much cheaper. The
  // same landmarks render() gives for (weights, pose).
  Landmarks project_landmarks(const Weights& weights, const Pose& pose);

  // Renders another person of the same topology from now on (a neutral mesh
  // from Character::identity_face); eyeballs, head pivot and framing follow it.
  // Requires: neutral.size() == character().vertex_count() (else InternalError).
  void set_face(std::vector<Vec3> neutral);

  // Steps of render(), public for tests and tools.
  void pose_mesh(const Weights& weights, bool with_normals = true);  // deform + eyes + normals + refit
  const std::vector<Vec3>& positions() const { return positions_; }  // model frame
  // At the supersampled size (config.width x config.supersample, ...).
  Camera camera(const Pose& pose) const;              // camera in the model frame
  // Requires: pose_mesh() done and `model_camera` from camera(); points come
  // back in output pixels (the supersampling divided out).
  Landmarks landmarks(const Camera& model_camera) const;
  const RayTracer& tracer() const { return tracer_; }
  // The first surface a detector sees along a unit ray from `origin` (the
  // model frame, as camera() gives): lashes are seen through, the hidden
  // helpers are not in the scene. Requires: pose_mesh() done.
  std::optional<Hit> first_opaque_hit(const Eigen::Vector3f& origin, const Eigen::Vector3f& dir) const;
  const Character& character() const { return character_; }

 private:
  struct Scene {
    Lighting lighting;  // lights in the world frame
    Vec3 skin;
    CameraLook look;
  };
  Scene scene_for(uint64_t seed) const;
  void adopt_face(std::vector<Vec3> neutral, const std::array<Eyeball, 2>& eyes, const Vec3& head_centre);
  void rotate_eyes(const Weights& weights);
  bool visible(const Eigen::Vector3f& origin, const Vec3& p) const;
  void update_normals();
  // The neutral's occlusion (once) and that of each target `weights` uses for
  // the first time; occlusion_of traces `vertices` on the character's own face.
  void build_occlusion(const Weights& weights);
  std::vector<float> occlusion_of(std::span<const uint32_t> vertices, const Weights& weights);
  void update_ambient(const Weights& weights);
  // The character's textures the drawn parts use, decoded, and per drawn
  // triangle which (base_texture_, normal_texture_; empty when none).
  void load_textures();
  void tint_textured(const Vec3& tint);

  const Character& character_;
  RenderConfig config_;
  Appearance appearance_;
  WorkerPool pool_;
  RayTracer tracer_;
  std::vector<Vec3> neutral_;          // the face being rendered
  std::array<Eyeball, 2> eyes_;
  Vec3 head_centre_, face_centre_;
  std::vector<Vec3> positions_, normals_, face_normals_;
  std::vector<uint32_t> adjacency_offsets_, adjacency_;  // vertex -> drawn triangles
  std::array<std::vector<uint32_t>, 2> eye_vertices_;
  std::array<int, 8> gaze_targets_{};  // kEyeLookNames, side-major; -1 absent
  std::vector<TextureMap> textures_;
  std::vector<int16_t> base_texture_, normal_texture_;
  std::vector<uint8_t> lash_triangle_;  // per tracer triangle
  std::vector<float> lash_cover_;       // per vertex: lash_cover() times palette.lash_opacity
  std::vector<Vec3> albedo_;
  std::vector<float> specular_;
  Vec3 albedo_skin_;  // skin colour albedo_ was computed for
  std::vector<float> radiance_;
  // Ambient occlusion (config occlusion_samples > 0): the vertices it shades,
  // the neutral face's per vertex, each target's change at weight 1 (sparse;
  // traced on the target's first use), and this frame's.
  std::vector<uint32_t> occlusion_shaded_;
  std::vector<float> ambient_base_, ambient_;
  std::vector<std::vector<std::pair<uint32_t, float>>> ambient_delta_;
  std::vector<uint8_t> delta_traced_;
};

// What `fxr render --landmarks` writes beside a frame: the 68 projected
// points (pixels, the centre of pixel (i, j) at (i, j)), their visibility and
// vertex ids, with the image's name and size, pose, seed and weights.
// Requires: `w`'s indices are c's targets. Ensures: the text ends in a newline.
std::string landmarks_json(const Frame& f, const Character& c, const Weights& w, const Pose& pose, uint64_t seed,
                           const std::string& image_name);

}  // namespace fxr::render
