#include "render/ray_tracer.hpp"

#include <embree3/rtcore.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <string>

#include "core/error.hpp"

namespace fxr::render {
namespace {

constexpr int kTile = 16;    // pixels per tile side
constexpr int kPacket = 4;   // 4x4 rays per packet
constexpr float kShadowBias = 2e-5f;  // metres along the normal: 0.02 mm

// A well-mixed 32-bit hash (turns the occlusion pattern per vertex).
inline uint32_t mix_hash(uint32_t x) {
  x ^= x >> 16; x *= 0x7FEB352Du; x ^= x >> 15; x *= 0x846CA68Bu; x ^= x >> 16;
  return x;
}

// Van der Corput's base-2 radical inverse: the second Hammersley coordinate.
inline float radical_inverse(uint32_t k) {
  k = (k << 16) | (k >> 16);
  k = ((k & 0x00FF00FFu) << 8) | ((k & 0xFF00FF00u) >> 8);
  k = ((k & 0x0F0F0F0Fu) << 4) | ((k & 0xF0F0F0F0u) >> 4);
  k = ((k & 0x33333333u) << 2) | ((k & 0xCCCCCCCCu) >> 2);
  k = ((k & 0x55555555u) << 1) | ((k & 0xAAAAAAAAu) >> 1);
  return float(k) * 2.3283064e-10f;
}

// A point of the unit disk for pixel (px, py): the 4x4 block of pixels around
// it takes the 16 strata of the square in Bayer order (neighbours far apart),
// jittered within each by a hash, then the square's elliptical grid mapping to
// the disk (two square roots, no trigonometry: this runs once a pixel).
// Deterministic per pixel, and any 4x4 window sees the whole disk.
inline Eigen::Vector2f disk_sample(uint32_t px, uint32_t py, uint32_t salt) {
  static constexpr uint8_t kBayer[16] = {0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5};
  const uint32_t k = kBayer[(py & 3u) * 4u + (px & 3u)];
  const uint32_t h = mix_hash(px * 0x9E3779B1u ^ mix_hash(py * 0x85EBCA77u ^ salt));
  const float a = (float(k & 3u) + float(h & 0xFFFFu) * (1.0f / 65536.0f)) * 0.5f - 1.0f;
  const float b = (float(k >> 2) + float(h >> 16) * (1.0f / 65536.0f)) * 0.5f - 1.0f;
  return {a * std::sqrt(1.0f - 0.5f * b * b), b * std::sqrt(1.0f - 0.5f * a * a)};
}

// A disk light's penumbra, drawn with one jittered shadow ray a pixel: each
// pixel's 0/1 visibility is averaged over a window about as wide as the
// penumbra a blocker 4 cm away casts (the jaw on the neck, the nose on the
// cheek), over the pixels at nearly the same depth, so that a shadow does not
// bleed across a silhouette (the chin over the neck). Separable: rows, then
// columns. `depth` is +inf where no surface was hit.
constexpr float kBlockerDistance = 0.04f;  // metres
constexpr float kDepthTolerance = 0.01f;   // metres
void smooth_visibility(std::vector<float>& vis, const std::vector<float>& depth, int w, int h, float angle,
                       float focal, WorkerPool& pool) {
  const size_t n = vis.size(), W = size_t(w);
  std::vector<float> radius(n), tmp(n);
  for (size_t p = 0; p < n; ++p) {
    radius[p] = std::isfinite(depth[p]) ? std::min(24.0f, 0.5f * angle * kBlockerDistance * focal / depth[p]) : 0.0f;
  }
  // Counts of the values below 1 and above 0 before each pixel along its
  // line: a window wholly lit (or wholly dark), most of a face, keeps its
  // value without a weighted sum.
  std::vector<uint32_t> below(n + std::max(W, size_t(h))), above(below.size());
  auto one_pass = [&](const std::vector<float>& in, std::vector<float>& out, bool rows) {
    // Prefix counts: along each row (W + 1 entries a row: entry x counts the
    // row's first x pixels), or down each column (entry (y, x) counts the
    // column's first y pixels).
    if (rows) {
      pool.parallel_for(size_t(h), [&](size_t y) {
        uint32_t b = 0, a = 0;
        for (size_t x = 0; x <= W; ++x) {
          const size_t c = y * (W + 1) + x;
          below[c] = b; above[c] = a;
          if (x < W) { b += in[y * W + x] < 1.0f; a += in[y * W + x] > 0.0f; }
        }
      });
    } else {
      for (size_t x = 0; x < W; ++x) below[x] = above[x] = 0;
      for (size_t y = 0; y < size_t(h); ++y) {
        for (size_t x = 0; x < W; ++x) {
          below[(y + 1) * W + x] = below[y * W + x] + (in[y * W + x] < 1.0f);
          above[(y + 1) * W + x] = above[y * W + x] + (in[y * W + x] > 0.0f);
        }
      }
    }
    pool.parallel_for(size_t(h), [&](size_t y) {
      for (size_t x = 0; x < W; ++x) {
        const size_t p = y * W + x;
        const float r = radius[p];
        if (r < 1.0f) {
          out[p] = in[p];
          continue;
        }
        const int i = rows ? int(x) : int(y), len = rows ? w : h, reach = static_cast<int>(r);
        const int lo = std::max(0, i - reach), hi = std::min(len - 1, i + reach);
        auto count = [&](const std::vector<uint32_t>& c) {
          return rows ? c[y * (W + 1) + size_t(hi) + 1] - c[y * (W + 1) + size_t(lo)]
                      : c[size_t(hi + 1) * W + x] - c[size_t(lo) * W + x];
        };
        if (count(below) == 0 || count(above) == 0) {
          out[p] = in[p];
          continue;
        }
        float sum = 0, weight = 0;
        for (int k = lo; k <= hi; ++k) {
          const size_t q = rows ? y * W + size_t(k) : size_t(k) * W + x;
          const float dz = std::abs(depth[q] - depth[p]);
          if (!(dz < kDepthTolerance)) continue;
          const float wk = (1.0f - float(std::abs(k - i)) / (r + 1.0f)) * (1.0f - dz / kDepthTolerance);
          sum += wk * in[q];
          weight += wk;
        }
        out[p] = sum / weight;  // weight > 0: the pixel itself counts
      }
    });
  };
  one_pass(vis, tmp, true);
  one_pass(tmp, vis, false);
}

// Embree's own text for the last error (it calls this from inside its API;
// check() turns it into an fxr::Error after each call that can fail).
void on_embree_error(void* message_out, RTCError, const char* message) {
  if (message_out && message) *static_cast<std::string*>(message_out) = message;
}

// The normal a tangent-space map sets at a hit: the frame's tangent runs
// along +u and its bitangent along -v (glTF: the map's +Y is up in the image,
// v grows downwards), both made orthogonal to the interpolated normal n.
Eigen::Vector3f mapped_normal(const Eigen::Vector3f& n, const Triangle& t, const Surface& s, const Vec3& m) {
  const Vec3 e1 = s.positions[t[1]] - s.positions[t[0]], e2 = s.positions[t[2]] - s.positions[t[0]];
  const Eigen::Vector2f d1 = s.uvs[t[1]] - s.uvs[t[0]], d2 = s.uvs[t[2]] - s.uvs[t[0]];
  const float det = d1.x() * d2.y() - d2.x() * d1.y();
  if (std::abs(det) < 1e-12f) return n;  // degenerate uvs: no frame
  // Only the directions matter: no division by det, just its sign.
  const float sign = det > 0 ? 1.0f : -1.0f;
  Eigen::Vector3f tu = sign * (e1 * d2.y() - e2 * d1.y()), tv = sign * (e2 * d1.x() - e1 * d2.x());
  tu -= n.dot(tu) * n;
  const float lu = tu.norm();
  if (lu < 1e-12f) return n;
  tu /= lu;
  Eigen::Vector3f b = n.cross(tu);
  if (b.dot(tv) > 0) b = -b;  // the bitangent points against +v
  Eigen::Vector3f out = m.x() * tu + m.y() * b + m.z() * n;
  const float l = out.norm();
  return l > 1e-12f ? Eigen::Vector3f(out / l) : n;
}

}  // namespace

TextureMap TextureMap::build(int width, int height, bool srgb, std::vector<uint8_t> rgb) {
  FXR_CHECK(width > 0 && height > 0 && rgb.size() == 3 * size_t(width) * size_t(height));
  TextureMap t;
  t.srgb = srgb;
  t.levels.push_back({width, height, std::move(rgb)});
  while (t.levels.back().width > 1 || t.levels.back().height > 1) {
    const Level& a = t.levels.back();
    Level b{std::max(1, a.width / 2), std::max(1, a.height / 2), {}};
    b.rgb.resize(3 * size_t(b.width) * size_t(b.height));
    for (int y = 0; y < b.height; ++y) {
      for (int x = 0; x < b.width; ++x) {
        for (int ch = 0; ch < 3; ++ch) {
          int sum = 0;  // the 2 x 2 block above (its edge repeated on an odd size)
          for (int k = 0; k < 4; ++k) {
            const int sx = std::min(a.width - 1, 2 * x + (k & 1)), sy = std::min(a.height - 1, 2 * y + (k >> 1));
            sum += a.rgb[3 * (size_t(sy) * size_t(a.width) + size_t(sx)) + size_t(ch)];
          }
          b.rgb[3 * (size_t(y) * size_t(b.width) + size_t(x)) + size_t(ch)] = static_cast<uint8_t>((sum + 2) / 4);
        }
      }
    }
    t.levels.push_back(std::move(b));
  }
  return t;
}

namespace {
// 8-bit sRGB to linear, once for all textures (a static table, not a
// function-local one with its guard on every tap).
const std::array<float, 256> kSrgbToLinear = [] {
  std::array<float, 256> table{};
  for (int i = 0; i < 256; ++i) table[size_t(i)] = decode_srgb(static_cast<uint8_t>(i));
  return table;
}();

// A normal map's byte to [-1, 1] (a table: no division per tap).
const std::array<float, 256> kByteToSigned = [] {
  std::array<float, 256> table{};
  for (int i = 0; i < 256; ++i) table[size_t(i)] = float(i) / 127.5f - 1.0f;
  return table;
}();

// i modulo n into [0, n): the division only for coordinates off the image.
inline size_t wrap(long i, int n) { return i >= 0 && i < n ? size_t(i) : size_t(((i % n) + n) % n); }
}  // namespace

Vec3 TextureMap::sample(const Eigen::Vector2f& uv, float lod) const {
  auto bilinear = [&](const Level& l) {
    // Texel centres at (i + 0.5) / width; wrap both ways (glTF's default sampler).
    const float x = uv.x() * float(l.width) - 0.5f, y = uv.y() * float(l.height) - 0.5f;
    const float fx = std::floor(x), fy = std::floor(y);
    const float ax = x - fx, ay = y - fy;
    const long ix = static_cast<long>(fx), iy = static_cast<long>(fy);
    const size_t x0 = wrap(ix, l.width), x1 = wrap(ix + 1, l.width), y0 = wrap(iy, l.height), y1 = wrap(iy + 1, l.height);
    const size_t w = static_cast<size_t>(l.width);
    auto texel = [&](size_t tx, size_t ty) {
      const uint8_t* p = l.rgb.data() + 3 * (ty * w + tx);
      const std::array<float, 256>& to = srgb ? kSrgbToLinear : kByteToSigned;
      return Vec3(to[p[0]], to[p[1]], to[p[2]]);
    };
    return Vec3((1 - ay) * ((1 - ax) * texel(x0, y0) + ax * texel(x1, y0)) +
                ay * ((1 - ax) * texel(x0, y1) + ax * texel(x1, y1)));
  };
  const float top = float(levels.size() - 1);
  const float at = std::clamp(std::isfinite(lod) ? lod : 0.0f, 0.0f, top);
  const auto lo = static_cast<size_t>(at);
  const float f = at - float(lo);
  if (f == 0 || lo + 1 >= levels.size()) return bilinear(levels[lo]);
  return (1 - f) * bilinear(levels[lo]) + f * bilinear(levels[lo + 1]);
}

struct RayTracer::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  RTCGeometry geometry = nullptr;
  float* vertices = nullptr;
  size_t vertex_count = 0;
  std::string embree_message;
  // Per Embree quad, its first triangle in triangles_, then the number of
  // triangles: quad q holds quad_first[q + 1] - quad_first[q] of them (a
  // quad of one triangle repeats its last vertex).
  std::vector<uint32_t> quad_first;

  // An Embree quad hit (quad, u, v) as fxr's triangle hit: Embree splits quad
  // (q0, q1, q2, q3) into (q0, q1, q3) and (q2, q3, q1), the second's
  // barycentrics reported as 1 - u and 1 - v (u + v > 1).
  void to_triangle(uint32_t& prim, float& u, float& v) const {
    const uint32_t q = prim;
    prim = quad_first[q];
    if (quad_first[q + 1] - prim == 2 && u + v > 1.0f) {
      ++prim;
      u = 1.0f - u;
      v = 1.0f - v;
    }
  }
};

namespace {

// Two triangles that share an edge, wound alike, as one quad: a's corner p
// off b, then p, q, r and r, q, d is the quad (p, q, d, r). None when they
// share no edge or run it the same way.
std::optional<std::array<uint32_t, 4>> quad_of(const Triangle& a, const Triangle& b) {
  for (size_t i = 0; i < 3; ++i) {
    const uint32_t p = a[i], q = a[(i + 1) % 3], r = a[(i + 2) % 3];
    if (std::find(b.begin(), b.end(), p) != b.end()) continue;
    for (size_t j = 0; j < 3; ++j) {  // b must run along the shared edge r -> q
      if (b[j] == r && b[(j + 1) % 3] == q) return std::array<uint32_t, 4>{p, q, b[(j + 2) % 3], r};
    }
    return std::nullopt;
  }
  return std::nullopt;
}

// Consecutive triangles as Embree quads (half the primitives for the refit to
// update and the rays to cross), each pair rotated in place to Embree's split
// of its quad; `first` gets each quad's first triangle, then tris.size().
std::vector<std::array<uint32_t, 4>> pair_triangles(std::vector<Triangle>& tris, std::vector<uint32_t>& first) {
  std::vector<std::array<uint32_t, 4>> quads;
  for (size_t k = 0; k < tris.size();) {
    first.push_back(uint32_t(k));
    const auto quad = k + 1 < tris.size() ? quad_of(tris[k], tris[k + 1]) : std::nullopt;
    if (quad) {
      const auto [p, q, d, r] = *quad;
      quads.push_back(*quad);
      tris[k] = {p, q, r};
      tris[k + 1] = {d, r, q};
      k += 2;
    } else {
      quads.push_back({tris[k][0], tris[k][1], tris[k][2], tris[k][2]});
      ++k;
    }
  }
  first.push_back(uint32_t(tris.size()));
  return quads;
}

void check(RTCDevice device, std::string& message, const char* what) {
  const RTCError e = rtcGetDeviceError(device);
  if (e == RTC_ERROR_NONE) return;
  const std::string text = message.empty() ? "code " + std::to_string(e) : message + ", code " + std::to_string(e);
  message.clear();
  throw Error(std::string("Embree failed in ") + what + " (" + text + ")");
}

}  // namespace

RayTracer::RayTracer(std::vector<Triangle> triangles, std::span<const Vec3> positions, unsigned threads)
    : impl_(std::make_unique<Impl>()), triangles_(std::move(triangles)) {
  const size_t vertex_count = positions.size();
  const std::string cfg = threads ? "threads=" + std::to_string(threads) : "";
  impl_->device = rtcNewDevice(cfg.c_str());
  if (!impl_->device) throw Error("Embree: cannot create a device (CPU without SSE2?)");
  rtcSetDeviceErrorFunction(impl_->device, on_embree_error, &impl_->embree_message);
  impl_->scene = rtcNewScene(impl_->device);
  // DYNAMIC: the mesh changes every frame (refit below). ROBUST: Embree's
  // fast quad test leaves cracks along the edges between quads (a ray
  // exactly on one, as along a sphere's meridian, passed through); the
  // robust one is watertight, and the quads with it still refit in half the
  // triangles' time (1.3 against 2.6 ms a frame at 256 px).
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_DYNAMIC | RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_LOW);
  const std::vector<std::array<uint32_t, 4>> quads = pair_triangles(triangles_, impl_->quad_first);
  impl_->geometry = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_QUAD);
  impl_->vertex_count = vertex_count;
  impl_->vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
      impl_->geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), vertex_count));
  auto* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
      impl_->geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT4, 4 * sizeof(uint32_t), quads.size()));
  check(impl_->device, impl_->embree_message, "buffer allocation");
  std::memcpy(idx, quads.data(), quads.size() * sizeof(quads[0]));
  // Deforming mesh: after this first build only refit the BVH (topology fixed).
  rtcSetGeometryBuildQuality(impl_->geometry, RTC_BUILD_QUALITY_REFIT);
  rtcAttachGeometry(impl_->scene, impl_->geometry);
  set_positions(positions);
}

RayTracer::~RayTracer() {
  if (impl_->geometry) rtcReleaseGeometry(impl_->geometry);
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  if (impl_->device) rtcReleaseDevice(impl_->device);
}

void RayTracer::set_positions(std::span<const Vec3> positions) {
  FXR_CHECK(positions.size() == impl_->vertex_count);
  std::memcpy(impl_->vertices, positions.data(), positions.size() * sizeof(Vec3));
  rtcUpdateGeometryBuffer(impl_->geometry, RTC_BUFFER_TYPE_VERTEX, 0);
  rtcCommitGeometry(impl_->geometry);
  rtcCommitScene(impl_->scene);
  check(impl_->device, impl_->embree_message, "BVH build/refit");
}

std::optional<Hit> RayTracer::intersect(const Eigen::Vector3f& o, const Eigen::Vector3f& d,
                                        float t_near) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh{};
  rh.ray.org_x = o.x(); rh.ray.org_y = o.y(); rh.ray.org_z = o.z();
  rh.ray.dir_x = d.x(); rh.ray.dir_y = d.y(); rh.ray.dir_z = d.z();
  rh.ray.tnear = t_near; rh.ray.tfar = std::numeric_limits<float>::infinity();
  rh.ray.mask = 0xFFFFFFFF;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
  impl_->to_triangle(rh.hit.primID, rh.hit.u, rh.hit.v);
  return Hit{rh.ray.tfar, rh.hit.primID, rh.hit.u, rh.hit.v};
}

bool RayTracer::occluded(const Eigen::Vector3f& o, const Eigen::Vector3f& d, float t_max) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay r{};
  r.org_x = o.x(); r.org_y = o.y(); r.org_z = o.z();
  r.dir_x = d.x(); r.dir_y = d.y(); r.dir_z = d.z();
  r.tnear = 0; r.tfar = t_max;
  r.mask = 0xFFFFFFFF;
  rtcOccluded1(impl_->scene, &ctx, &r);
  return r.tfar < 0;
}

void RayTracer::render(const Camera& cam, const Lighting& lighting, const Surface& s,
                       WorkerPool& pool, std::vector<float>& out) const {
  const int w = cam.width(), h = cam.height();
  out.assign(size_t(w) * size_t(h) * 3, 0.0f);
  const int tiles_x = (w + kTile - 1) / kTile, tiles_y = (h + kTile - 1) / kTile;
  const Eigen::Vector3f origin = cam.origin().cast<float>();
  const Eigen::Matrix3d rot = cam.world_from_camera().linear();
  const float inv_f = static_cast<float>(1.0 / cam.focal());
  const float cx = static_cast<float>(cam.cx()), cy = static_cast<float>(cam.cy());
  const Eigen::Matrix3f r = rot.cast<float>();

  // Pixels outside the projected bounding box of the mesh cannot hit it: those
  // tiles get the background without tracing (exact while the box is in front).
  RTCBounds b;
  rtcGetSceneBounds(impl_->scene, &b);
  Eigen::AlignedBox2d screen;
  bool all_in_front = true;
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::Vector3d p(corner & 1 ? b.upper_x : b.lower_x, corner & 2 ? b.upper_y : b.lower_y,
                            corner & 4 ? b.upper_z : b.lower_z);
    all_in_front &= cam.depth(p) > 1e-6;
    screen.extend(cam.project(p));
  }
  if (!all_in_front) screen = Eigen::AlignedBox2d(Eigen::Vector2d(-1e9, -1e9), Eigen::Vector2d(1e9, 1e9));

  const Backdrop backdrop = lighting.backdrop();
  const bool flat = backdrop.shapes.empty() && backdrop.gradient == 0;
  const float inv_w = 1.0f / static_cast<float>(w), inv_h = 1.0f / static_cast<float>(h);
  auto behind = [&](int px, int py) {
    return flat ? lighting.background : backdrop.at((static_cast<float>(px) + 0.5f) * inv_w,
                                                    (static_cast<float>(py) + 0.5f) * inv_h);
  };
  // Disk lights' shadows: each pixel's unshadowed light and 0/1 visibility are
  // kept, the visibility smoothed once every tile is traced.
  struct SoftShadow {
    Eigen::Vector3f across1, across2;  // the disk's axes, scaled to its radius
    std::vector<float> light, visible;
  };
  std::vector<std::optional<SoftShadow>> soft(lighting.lights.size());
  std::vector<float> depth;
  for (size_t j = 0; j < lighting.lights.size(); ++j) {
    const Light& l = lighting.lights[j];
    if (!l.shadows || !(l.angle > 0)) continue;
    SoftShadow& ss = soft[j].emplace();
    const Eigen::Vector3f helper = std::abs(l.direction.x()) < 0.9f ? Eigen::Vector3f::UnitX() : Eigen::Vector3f::UnitY();
    const float radius = std::tan(0.5f * std::min(l.angle, 3.0f));
    ss.across1 = radius * l.direction.cross(helper).normalized();
    ss.across2 = radius * l.direction.cross(ss.across1.normalized());
    ss.light.assign(out.size(), 0.0f);
    ss.visible.assign(out.size() / 3, 1.0f);
  }
  if (std::any_of(soft.begin(), soft.end(), [](const auto& d) { return d.has_value(); })) {
    depth.assign(out.size() / 3, std::numeric_limits<float>::infinity());
  }
  const bool see_through = !s.hair.empty() && !s.hair_cover.empty();
  float strand_light = lighting.ambient;
  for (const Light& l : lighting.lights) strand_light += 0.5f * l.intensity;
  pool.parallel_for(size_t(tiles_x) * size_t(tiles_y), [&](size_t tile) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    const int tx = static_cast<int>(tile % size_t(tiles_x)) * kTile;
    const int ty = static_cast<int>(tile / size_t(tiles_x)) * kTile;
    if (tx + kTile < screen.min().x() - 1 || tx > screen.max().x() + 1 || ty + kTile < screen.min().y() - 1 ||
        ty > screen.max().y() + 1) {
      for (int y = ty; y < std::min(ty + kTile, h); ++y) {
        for (int x = tx; x < std::min(tx + kTile, w); ++x) {
          float* o = out.data() + (size_t(y) * size_t(w) + size_t(x)) * 3;
          const Vec3 bg = behind(x, y);
          o[0] = bg.x(); o[1] = bg.y(); o[2] = bg.z();
        }
      }
      return;
    }
    for (int py0 = ty; py0 < std::min(ty + kTile, h); py0 += kPacket) {
      for (int px0 = tx; px0 < std::min(tx + kTile, w); px0 += kPacket) {
        alignas(64) int valid[16];
        alignas(64) RTCRayHit16 rh;
        std::array<Eigen::Vector3f, 16> dirs;
        for (int i = 0; i < 16; ++i) {
          const int px = px0 + i % kPacket, py = py0 + i / kPacket;
          valid[i] = (px < w && py < h) ? -1 : 0;
          Eigen::Vector3f d = r * Eigen::Vector3f((static_cast<float>(px) - cx) * inv_f,
                                                  (static_cast<float>(py) - cy) * inv_f, 1.0f);
          dirs[size_t(i)] = d;  // unnormalised: Embree does not need it, t scales with |d|
          rh.ray.org_x[i] = origin.x(); rh.ray.org_y[i] = origin.y(); rh.ray.org_z[i] = origin.z();
          rh.ray.dir_x[i] = d.x(); rh.ray.dir_y[i] = d.y(); rh.ray.dir_z[i] = d.z();
          rh.ray.tnear[i] = 0; rh.ray.tfar[i] = std::numeric_limits<float>::infinity();
          rh.ray.mask[i] = 0xFFFFFFFF; rh.ray.time[i] = 0; rh.ray.flags[i] = 0;
          rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect16(valid, impl_->scene, &ctx, &rh);
        auto to_triangles = [&](const int* lanes) {
          for (int i = 0; i < 16; ++i) {
            if (lanes[i] && rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID) impl_->to_triangle(rh.hit.primID[i], rh.hit.u[i], rh.hit.v[i]);
          }
        };
        to_triangles(valid);
        // Lashes in front of a pixel cover part of it (a strand is far
        // thinner than a pixel): their cover blends their colour over what
        // lies behind, as a camera integrates it. A strand's own shading is
        // taken as the ambient plus half of each light (it is nearly black).
        std::array<float, 16> through;
        through.fill(1.0f);
        std::array<Eigen::Vector3f, 16> lashes;
        lashes.fill(Eigen::Vector3f::Zero());
        // Up to 12 strips in turn: ICT stacks three a lid, and a grazing ray
        // crosses a curled one twice.
        for (int pass = 0; see_through && pass < 12; ++pass) {
          alignas(64) int again[16];
          bool any = false;
          for (int i = 0; i < 16; ++i) {
            again[i] = 0;
            if (!valid[i] || rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID || !s.hair[rh.hit.primID[i]]) continue;
            const Triangle& t = triangles_[rh.hit.primID[i]];
            const float u = rh.hit.u[i], v = rh.hit.v[i], w0 = 1 - u - v;
            const float cover = w0 * s.hair_cover[t[0]] + u * s.hair_cover[t[1]] + v * s.hair_cover[t[2]];
            if (cover >= 1.0f) continue;  // solid: shaded as any surface
            const Eigen::Vector3f a = w0 * s.albedo[t[0]] + u * s.albedo[t[1]] + v * s.albedo[t[2]];
            lashes[size_t(i)] += (through[size_t(i)] * cover * strand_light) * a;
            through[size_t(i)] *= 1.0f - cover;
            again[i] = -1;
            any = true;
            rh.ray.tnear[i] = rh.ray.tfar[i] + 1e-5f;
            rh.ray.tfar[i] = std::numeric_limits<float>::infinity();
            rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
          }
          if (!any) break;
          rtcIntersect16(again, impl_->scene, &ctx, &rh);
          to_triangles(again);
        }

        // Shading inputs per lane.
        std::array<Eigen::Vector3f, 16> pos, nrm, alb;
        std::array<float, 16> spec{}, ambient_open{};
        std::array<Eigen::Vector3f, 16> colour;
        bool hit[16];
        for (int i = 0; i < 16; ++i) {
          hit[i] = valid[i] && rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
          if (!hit[i]) {
            colour[size_t(i)] = valid[i] ? behind(px0 + i % kPacket, py0 + i / kPacket) : lighting.background;
            continue;
          }
          const Triangle& t = triangles_[rh.hit.primID[i]];
          const float u = rh.hit.u[i], v = rh.hit.v[i], w0 = 1 - u - v;
          Eigen::Vector3f n = w0 * s.normals[t[0]] + u * s.normals[t[1]] + v * s.normals[t[2]];
          n *= 1.0f / std::sqrt(n.squaredNorm());  // one division, not three
          alb[size_t(i)] = w0 * s.albedo[t[0]] + u * s.albedo[t[1]] + v * s.albedo[t[2]];
          if (!s.base_texture.empty()) {
            const int16_t bt = s.base_texture[rh.hit.primID[i]], nt = s.normal_texture[rh.hit.primID[i]];
            if (bt >= 0 || nt >= 0) {
              const Eigen::Vector2f uv = w0 * s.uvs[t[0]] + u * s.uvs[t[1]] + v * s.uvs[t[2]];
              // The pixel's footprint in texels: its size on the surface (depth / focal)
              // times the triangle's texels per metre.
              const float world2 = (s.positions[t[1]] - s.positions[t[0]]).cross(s.positions[t[2]] - s.positions[t[0]]).norm();
              const Eigen::Vector2f d1 = s.uvs[t[1]] - s.uvs[t[0]], d2 = s.uvs[t[2]] - s.uvs[t[0]];
              const float uv2 = std::abs(d1.x() * d2.y() - d2.x() * d1.y());
              const float footprint = rh.ray.tfar[i] * inv_f * std::sqrt(uv2 / std::max(world2, 1e-20f));
              auto look_up = [&](int16_t k) {
                const TextureMap& m = s.textures[size_t(k)];
                const float texels = footprint * std::sqrt(float(m.levels[0].width) * float(m.levels[0].height));
                return m.sample(uv, std::log2(std::max(texels, 1e-6f)));
              };
              if (bt >= 0) alb[size_t(i)] = alb[size_t(i)].cwiseProduct(look_up(bt));
              if (nt >= 0) n = mapped_normal(n, t, s, look_up(nt));
            }
          }
          const Eigen::Vector3f& d = dirs[size_t(i)];
          if (n.dot(d) > 0) n = -n;  // shade the side we see (lashes are open strips)
          nrm[size_t(i)] = n;
          pos[size_t(i)] = origin + rh.ray.tfar[i] * d;
          dirs[size_t(i)] = d * (1.0f / std::sqrt(d.squaredNorm()));  // unit view ray for the highlight
          spec[size_t(i)] = w0 * s.specular[t[0]] + u * s.specular[t[1]] + v * s.specular[t[2]];
          const float amb = s.ambient.empty()
                                ? 1.0f
                                : w0 * s.ambient[t[0]] + u * s.ambient[t[1]] + v * s.ambient[t[2]];
          ambient_open[size_t(i)] = amb;
          colour[size_t(i)] = lighting.ambient * amb * alb[size_t(i)];
        }
        if (!depth.empty()) {
          for (int i = 0; i < 16; ++i) {
            if (hit[i]) depth[size_t(py0 + i / kPacket) * size_t(w) + size_t(px0 + i % kPacket)] = rh.ray.tfar[i];
          }
        }
        for (size_t j = 0; j < lighting.lights.size(); ++j) {
          const Light& light = lighting.lights[j];
          SoftShadow* disk = soft[j] ? &*soft[j] : nullptr;
          alignas(64) int svalid[16];
          alignas(64) RTCRay16 sr;
          float ndotl[16];
          bool any = false;
          for (int i = 0; i < 16; ++i) {
            ndotl[i] = hit[i] ? nrm[size_t(i)].dot(light.direction) : 0.0f;
            svalid[i] = (ndotl[i] > 0 && light.shadows) ? -1 : 0;
            any |= svalid[i] != 0;
            if (!light.shadows) continue;  // no packet to fill
            const Eigen::Vector3f o = hit[i] ? Eigen::Vector3f(pos[size_t(i)] + kShadowBias * nrm[size_t(i)]) : origin;
            Eigen::Vector3f to = light.direction;
            if (disk) {
              const Eigen::Vector2f e = disk_sample(uint32_t(px0 + i % kPacket), uint32_t(py0 + i / kPacket), uint32_t(j));
              to += e.x() * disk->across1 + e.y() * disk->across2;
            }
            sr.org_x[i] = o.x(); sr.org_y[i] = o.y(); sr.org_z[i] = o.z();
            sr.dir_x[i] = to.x(); sr.dir_y[i] = to.y(); sr.dir_z[i] = to.z();
            sr.tnear[i] = 0; sr.tfar[i] = std::numeric_limits<float>::infinity();
            sr.mask[i] = 0xFFFFFFFF; sr.time[i] = 0; sr.flags[i] = 0;
          }
          if (any) {
            RTCIntersectContext sctx;
            rtcInitIntersectContext(&sctx);
            sctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;  // parallel rays from nearby points
            rtcOccluded16(svalid, impl_->scene, &sctx, &sr);
          }
          for (int i = 0; i < 16; ++i) {
            if (ndotl[i] <= 0) continue;
            const bool shadowed = light.shadows && sr.tfar[i] < 0;
            if (shadowed && !disk) continue;
            const size_t k = size_t(i);
            // A light without shadows stands for a soft one (a fill): what
            // hides a point from the ambient hides it from that light too.
            const float seen = light.shadows ? 1.0f : ambient_open[k];
            Eigen::Vector3f lit = seen * light.intensity * ndotl[i] * alb[k];
            if (spec[k] > 0) {
              Eigen::Vector3f hv = light.direction - dirs[k];
              hv *= 1.0f / std::sqrt(hv.squaredNorm());
              float nh = std::max(0.0f, nrm[k].dot(hv));
              for (int p = 0; p < 5; ++p) nh *= nh;  // Blinn-Phong exponent 32, no pow()
              lit += Eigen::Vector3f::Constant(seen * light.intensity * spec[k] * nh);
            }
            if (!disk) {
              colour[k] += lit;
              continue;
            }
            const size_t px = size_t(py0 + i / kPacket) * size_t(w) + size_t(px0 + i % kPacket);
            lit *= through[k];  // the lashes in front take their share now
            disk->light[3 * px] = lit.x(); disk->light[3 * px + 1] = lit.y(); disk->light[3 * px + 2] = lit.z();
            disk->visible[px] = shadowed ? 0.0f : 1.0f;
          }
        }
        for (int i = 0; i < 16; ++i) {
          if (!valid[i]) continue;
          const int px = px0 + i % kPacket, py = py0 + i / kPacket;
          float* o = out.data() + (size_t(py) * size_t(w) + size_t(px)) * 3;
          const Eigen::Vector3f c = through[size_t(i)] * colour[size_t(i)] + lashes[size_t(i)];
          o[0] = c.x(); o[1] = c.y(); o[2] = c.z();
        }
      }
    }
  });
  for (size_t j = 0; j < soft.size(); ++j) {
    if (!soft[j]) continue;
    SoftShadow& disk = *soft[j];
    smooth_visibility(disk.visible, depth, w, h, lighting.lights[j].angle, 1.0f / inv_f, pool);
    for (size_t p = 0; p < disk.visible.size(); ++p) {
      for (size_t ch = 0; ch < 3; ++ch) out[3 * p + ch] += disk.visible[p] * disk.light[3 * p + ch];
    }
  }
}

void RayTracer::vertex_occlusion(std::span<const Vec3> positions, std::span<const Vec3> normals,
                                 std::span<const uint32_t> vertices, int samples, float distance, WorkerPool& pool,
                                 std::span<float> open) const {
  FXR_CHECK(open.size() == vertices.size() && samples >= 1);
  constexpr size_t kChunk = 256;
  pool.parallel_for((vertices.size() + kChunk - 1) / kChunk, [&](size_t c) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    for (size_t j = c * kChunk; j < std::min(vertices.size(), (c + 1) * kChunk); ++j) {
      const uint32_t vid = vertices[j];
      const Eigen::Vector3f n = normals[vid];
      const Eigen::Vector3f a = std::abs(n.x()) < 0.9f ? Eigen::Vector3f::UnitX() : Eigen::Vector3f::UnitY();
      const Eigen::Vector3f tx = n.cross(a).normalized(), ty = n.cross(tx);
      const Eigen::Vector3f o = positions[vid] + kShadowBias * n;
      const uint32_t h = mix_hash(vid);
      const float shift_u = float(h & 0xFFFF) / 65536.0f, shift_v = float(h >> 16) / 65536.0f;
      int unblocked = 0;
      for (int k0 = 0; k0 < samples; k0 += 16) {
        alignas(64) int valid[16];
        alignas(64) RTCRay16 r;
        for (int i = 0; i < 16; ++i) {
          const int k = k0 + i;
          valid[i] = k < samples ? -1 : 0;
          // Hammersley point k, shifted per vertex, on a cosine lobe.
          const float u1 = std::fmod((float(k) + 0.5f) / float(samples) + shift_u, 1.0f);
          const float u2 = std::fmod(radical_inverse(uint32_t(k)) + shift_v, 1.0f);
          const float rr = std::sqrt(u1), phi = 6.2831853f * u2;
          const Eigen::Vector3f d =
              rr * std::cos(phi) * tx + rr * std::sin(phi) * ty + std::sqrt(std::max(0.0f, 1 - u1)) * n;
          r.org_x[i] = o.x(); r.org_y[i] = o.y(); r.org_z[i] = o.z();
          r.dir_x[i] = d.x(); r.dir_y[i] = d.y(); r.dir_z[i] = d.z();
          r.tnear[i] = 0; r.tfar[i] = distance;
          r.mask[i] = 0xFFFFFFFF; r.time[i] = 0; r.flags[i] = 0;
        }
        rtcOccluded16(valid, impl_->scene, &ctx, &r);
        for (int i = 0; i < 16; ++i) unblocked += (valid[i] && r.tfar[i] >= 0) ? 1 : 0;
      }
      open[j] = float(unblocked) / float(samples);
    }
  });
}

namespace {

// A table over linear light, fine enough (1/16384) that every bucket lies inside
// one 8-bit code (the darkest codes are 1/3300 wide): exact rounding of the sRGB
// curve without a pow() per pixel.
constexpr int kSrgbTable = 16384;

const std::array<uint8_t, kSrgbTable>& srgb_table() {
  static const std::array<uint8_t, kSrgbTable> table = [] {
    std::array<uint8_t, kSrgbTable> t{};
    for (int i = 0; i < kSrgbTable; ++i) {
      const double x = (i + 0.5) / kSrgbTable;
      const double s = x <= 0.0031308 ? 12.92 * x : 1.055 * std::pow(x, 1.0 / 2.4) - 0.055;
      t[size_t(i)] = static_cast<uint8_t>(std::lround(s * 255.0));
    }
    return t;
  }();
  return table;
}

inline uint8_t lookup(const std::array<uint8_t, kSrgbTable>& t, float x) {
  if (!(x > 0.0f)) return 0;  // also NaN
  if (x >= 1.0f) return 255;
  return t[size_t(x * kSrgbTable)];
}

}  // namespace

uint8_t encode_srgb(float x) { return lookup(srgb_table(), x); }

float decode_srgb(uint8_t c) {
  const double x = c / 255.0;
  return static_cast<float>(x <= 0.04045 ? x / 12.92 : std::pow((x + 0.055) / 1.055, 2.4));
}

void encode_srgb(std::span<const float> linear, uint8_t* out) {
  const auto& t = srgb_table();
  for (size_t i = 0; i < linear.size(); ++i) out[i] = lookup(t, linear[i]);
}

}  // namespace fxr::render
