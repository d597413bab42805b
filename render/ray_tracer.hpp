#pragma once
// An Embree scene for one deforming triangle mesh (traced as quads where two
// consecutive triangles share an edge; hits name the triangle) and a direct-lighting shader
// (ambient + directional lights with hard or soft shadows + Blinn-Phong
// highlight; hair strands blended over what lies behind them).
// Rays are traced in coherent 4x4 packets over 16x16 tiles on a worker pool.
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "core/character.hpp"
#include "core/parallel.hpp"
#include "render/camera.hpp"
#include "render/camera_look.hpp"

namespace fxr::render {

struct Light {
  Vec3 direction = Vec3(0, 0, 1);  // unit, from the surface towards the light
  float intensity = 1.0f;
  bool shadows = true;
  // Angular diameter of the light (radians, as Blender's sun angle). 0: a
  // point at infinity and hard shadows; > 0: a disk whose penumbra the tracer
  // draws with one jittered shadow ray a pixel, smoothed over the neighbours
  // at the same depth (a window or a softbox, not the sun).
  float angle = 0.0f;
};

struct Lighting {
  float ambient = 0.0f;
  std::vector<Light> lights;
  Vec3 background = Vec3::Zero();  // linear RGB behind the head
  std::vector<Backdrop::Shape> clutter;  // and what stands there (Backdrop)
  float gradient = 0;
  Backdrop backdrop() const { return {background, gradient, clutter}; }
};

// A texture as the tracer samples it: repeating, row 0 at v = 0 (glTF's
// image orientation), with box-filtered mip levels so that a 2k map seen at
// 256 px is its average, not a sparkle of single texels. Kept as bytes (a 4k
// map is 64 MB with its levels, not 270, in each renderer), decoded per tap.
struct TextureMap {
  struct Level {
    int width = 0, height = 0;
    std::vector<uint8_t> rgb;  // row-major, 3 bytes a texel
  };
  bool srgb = true;           // a base colour (sRGB -> linear); else a normal map (byte -> [-1, 1])
  std::vector<Level> levels;  // [0] the image, then each half the last, down to 1 x 1

  // Requires: rgb.size() == 3 * width * height > 0.
  static TextureMap build(int width, int height, bool srgb, std::vector<uint8_t> rgb);
  // Bilinear within a level, linear between two: `lod` is log2 of the
  // level-0 texels one pixel covers (<= 0: the image itself).
  Vec3 sample(const Eigen::Vector2f& uv, float lod = 0) const;
};

// Per-vertex shading inputs, interpolated across triangles.
struct Surface {
  std::span<const Vec3> normals;
  std::span<const Vec3> albedo;    // linear RGB
  std::span<const float> specular;  // highlight strength
  // How much of the ambient light reaches each vertex (0-1, ambient occlusion);
  // empty: all of it.
  std::span<const float> ambient{};
  // Per tracer triangle, 1 where it is hair (lashes): such a triangle covers
  // the interpolated per-vertex `hair_cover` of each pixel it crosses (strands
  // thinner than a pixel), blended over what lies behind it. Empty cover:
  // hair is drawn as any surface.
  std::span<const uint8_t> hair{};
  std::span<const float> hair_cover{};
  // Textures (an imported head's): per tracer triangle the texture its
  // albedo is multiplied by and the normal map that bends its normal (-1:
  // none), sampled at the interpolated uvs. Empty spans: untextured.
  std::span<const int16_t> base_texture{};
  std::span<const int16_t> normal_texture{};
  std::span<const Eigen::Vector2f> uvs{};
  std::span<const Vec3> positions{};  // for the normal maps' tangent frames
  std::span<const TextureMap> textures{};
};

struct Hit {
  float t = 0;
  uint32_t triangle = 0;  // index into the tracer's triangle list
  float u = 0, v = 0;     // barycentrics of vertices 1 and 2
};

class RayTracer {
 public:
  // Builds the BVH's topology on `positions` (a fixed mesh, so that what is
  // drawn later does not depend on what was drawn first: set_positions only
  // refits it, and which of two triangles a ray along their shared edge hits
  // follows the topology). `threads` sizes Embree's own pool (0: all cores).
  // Requires: every index < positions.size(). Throws fxr::Error when Embree fails.
  RayTracer(std::vector<Triangle> triangles, std::span<const Vec3> positions, unsigned threads);
  ~RayTracer();
  RayTracer(const RayTracer&) = delete;
  RayTracer& operator=(const RayTracer&) = delete;

  // Copies positions (as many as the constructor's) into Embree's vertex
  // buffer and refits the BVH. Requires: no intersect/occluded/render running
  // meanwhile (those are const and may run on many threads together).
  void set_positions(std::span<const Vec3> positions);

  // First hit beyond t_near along a unit direction; Hit::t is its distance.
  std::optional<Hit> intersect(const Eigen::Vector3f& origin, const Eigen::Vector3f& dir,
                               float t_near = 0.0f) const;
  // True when something lies between origin and origin + t_max * dir.
  bool occluded(const Eigen::Vector3f& origin, const Eigen::Vector3f& dir, float t_max) const;

  // Linear RGB radiance, row-major, 3 floats a pixel. Camera and lights must be
  // in the mesh's coordinates. Requires: surface spans one entry per vertex;
  // `pool` not in use elsewhere. Ensures: radiance resized to camera width x
  // height x 3, unclamped (encode_srgb clamps); each pixel independent of scheduling.
  void render(const Camera& camera, const Lighting& lighting, const Surface& surface,
              WorkerPool& pool, std::vector<float>& radiance) const;

  // Ambient occlusion at vertices: the fraction of `samples` cosine-weighted
  // rays over each vertex's hemisphere (about its unit normal) that travel
  // `distance` without a hit, for vertices[j] into open[j]. The rays follow a
  // fixed pattern turned per vertex id: deterministic. Requires: the BVH holds
  // `positions` (set_positions), open.size() == vertices.size(), samples >= 1.
  void vertex_occlusion(std::span<const Vec3> positions, std::span<const Vec3> normals,
                        std::span<const uint32_t> vertices, int samples, float distance, WorkerPool& pool,
                        std::span<float> open) const;

  // The constructor's triangles in their order, each paired one rotated (the
  // same triangle, wound alike) to its place in its quad.
  const std::vector<Triangle>& triangles() const { return triangles_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::vector<Triangle> triangles_;
};

// Linear [0,1] -> 8-bit sRGB, one value or a whole buffer: <= 0 and NaN give 0,
// >= 1 gives 255. Requires: `out` holds linear.size() bytes.
uint8_t encode_srgb(float linear);
void encode_srgb(std::span<const float> linear, uint8_t* out);
// 8-bit sRGB -> linear [0,1] (the exact curve).
float decode_srgb(uint8_t c);

}  // namespace fxr::render
