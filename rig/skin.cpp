#include "rig/skin.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "core/appearance.hpp"
#include "core/error.hpp"
#include "core/image.hpp"
#include "render/ray_tracer.hpp"

namespace fxr::rig {
namespace {

// A hash of a lattice point in [-1, 1].
float lattice(uint64_t seed, int x, int y, int z) {
  uint64_t h = seed * 0x9E3779B97F4A7C15ull ^ uint64_t(uint32_t(x)) * 0xBF58476D1CE4E5B9ull ^
               uint64_t(uint32_t(y)) * 0x94D049BB133111EBull ^ uint64_t(uint32_t(z)) * 0xD6E8FEB86659FD93ull;
  h ^= h >> 31;
  h *= 0x7FB5D329728EA185ull;
  h ^= h >> 27;
  h *= 0x81DADEF4BC2DD44Dull;
  h ^= h >> 33;
  return static_cast<float>(h >> 40) * (2.0f / 16777216.0f) - 1.0f;
}

// Smooth value noise in [-1, 1]; p in cells.
float noise(uint64_t seed, const Vec3& p) {
  const Vec3 f(std::floor(p.x()), std::floor(p.y()), std::floor(p.z()));
  const Vec3 t = p - f;
  const Vec3 s = t.cwiseProduct(t).cwiseProduct(Vec3::Constant(3) - 2 * t);
  const int x = int(f.x()), y = int(f.y()), z = int(f.z());
  float out = 0;
  for (int k = 0; k < 8; ++k) {
    const int dx = k & 1, dy = (k >> 1) & 1, dz = k >> 2;
    const float w = (dx ? s.x() : 1 - s.x()) * (dy ? s.y() : 1 - s.y()) * (dz ? s.z() : 1 - s.z());
    out += w * lattice(seed, x + dx, y + dy, z + dz);
  }
  return out;
}

// Two octaves, so a blotch has a ragged edge.
float fbm(uint64_t seed, const Vec3& p) { return (noise(seed, p) + 0.5f * noise(seed + 7, 2.03f * p)) / 1.5f; }

float gauss(const Vec3& p, const Vec3& centre, float sigma) {
  return std::exp(-(p - centre).squaredNorm() / (2 * sigma * sigma));
}

bool is_skin(const std::string& part) { return part_material(part) == Material::Skin; }

}  // namespace

Character with_painted_skin(const Character& c, const SkinOptions& o) {
  if (!c.textures.empty()) throw Error(c.identity + ": the character has textures of its own; they are kept, not painted over");
  if (o.width < 64 || o.width > 8192 || o.height < 64 || o.height > 8192) {
    throw Error("skin texture size " + std::to_string(o.width) + "x" + std::to_string(o.height) + ": must be 64-8192 a side");
  }
  const size_t n = c.vertex_count();
  std::vector<uint8_t> skin(n, 0);
  float ylo = 1e9f, yhi = -1e9f;
  for (const VertexRange& p : c.parts) {
    if (!is_skin(p.name)) continue;
    for (uint32_t v = p.first; v < p.first + p.count; ++v) {
      skin[v] = 1;
      ylo = std::min(ylo, c.neutral[v].y());
      yhi = std::max(yhi, c.neutral[v].y());
    }
  }
  if (ylo > yhi) throw Error(c.identity + ": no skin part (face, head_neck, skin) to paint");

  // Around the head's vertical axis through the eyes' midpoint, the face at
  // u = 0.5; top to bottom in v. Texels come out near square (a head is about
  // twice as far around as it is tall).
  Character out = c;
  out.uvs.assign(n, Eigen::Vector2f::Zero());
  const float span = std::max(yhi - ylo, 1e-6f);
  for (uint32_t v = 0; v < n; ++v) {
    if (!skin[v]) continue;
    const Vec3 d = c.neutral[v] - c.head_centre;
    out.uvs[v] = {0.5f + std::atan2(d.x(), d.z()) / (2 * std::numbers::pi_v<float>),
                  0.005f + 0.99f * (yhi - c.neutral[v].y()) / span};
  }

  const Appearance a = compute_appearance(c);
  const std::vector<Vec3> albedo = vertex_albedo(a, default_palette());
  std::vector<float> brow(n, 0.0f);  // how much of a vertex is painted brow
  for (uint32_t v = 0; v < n; ++v) brow[v] = a.material[v] == Material::Brow ? 1 - a.skin_mix[v] : 0.0f;
  const auto at = [&](int i) { return c.neutral[c.landmarks[size_t(i)]]; };
  const Vec3 nose = at(30), cheek_r = 0.5f * (at(3) + at(31)), cheek_l = 0.5f * (at(13) + at(35));

  const int w = o.width, h = o.height;
  const size_t texels = size_t(w) * size_t(h);
  std::vector<Vec3> colour(texels, Vec3::Zero());
  std::vector<float> relief(texels, 0.0f);
  std::vector<uint8_t> covered(texels, 0);
  // Surfaces behind others along the projection (the inner lips behind the
  // outer, a lid's rim behind the lid) share their texels: the outermost,
  // the one the camera sees, paints them.
  std::vector<float> radius(texels, -1.0f);
  const uint64_t seed = o.seed;
  for (const Triangle& t : c.triangles) {
    if (!skin[t[0]] || !skin[t[1]] || !skin[t[2]]) continue;
    Eigen::Vector2f q[3];
    float umin = 2, umax = -1;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2f& uv = out.uvs[t[size_t(k)]];
      q[k] = {uv.x() * float(w) - 0.5f, uv.y() * float(h) - 0.5f};  // texel centres on integers
      umin = std::min(umin, uv.x());
      umax = std::max(umax, uv.x());
    }
    if (umax - umin > 0.5f) continue;  // across the seam at the back: left to the fill below
    const float area = (q[1] - q[0]).x() * (q[2] - q[0]).y() - (q[2] - q[0]).x() * (q[1] - q[0]).y();
    if (std::abs(area) < 1e-12f) continue;
    const int x0 = std::max(0, int(std::floor(std::min({q[0].x(), q[1].x(), q[2].x()})))),
              x1 = std::min(w - 1, int(std::ceil(std::max({q[0].x(), q[1].x(), q[2].x()})))),
              y0 = std::max(0, int(std::floor(std::min({q[0].y(), q[1].y(), q[2].y()})))),
              y1 = std::min(h - 1, int(std::ceil(std::max({q[0].y(), q[1].y(), q[2].y()}))));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2f p(static_cast<float>(x), static_cast<float>(y));
        auto edge = [&](int i, int j) {
          return ((q[j] - q[i]).x() * (p - q[i]).y() - (p - q[i]).x() * (q[j] - q[i]).y()) / area;
        };
        const float b0 = edge(1, 2), b1 = edge(2, 0), b2 = edge(0, 1);
        if (b0 < -1e-4f || b1 < -1e-4f || b2 < -1e-4f) continue;
        const size_t k = size_t(y) * size_t(w) + size_t(x);
        const Vec3 pos = b0 * c.neutral[t[0]] + b1 * c.neutral[t[1]] + b2 * c.neutral[t[2]];
        const float r = Eigen::Vector2f(pos.x() - c.head_centre.x(), pos.z() - c.head_centre.z()).norm();
        if (r <= radius[k]) continue;
        radius[k] = r;
        Vec3 alb = b0 * albedo[t[0]] + b1 * albedo[t[1]] + b2 * albedo[t[2]];
        const float hair = b0 * brow[t[0]] + b1 * brow[t[1]] + b2 * brow[t[2]];
        // Blotches over ~2 cm and ~6 mm, the red channel with a blotching of its own.
        alb *= 1 + o.mottling * (0.7f * fbm(seed, pos / 0.02f) + 0.3f * fbm(seed + 1, pos / 0.006f));
        alb.x() *= 1 + 0.5f * o.mottling * fbm(seed + 2, pos / 0.03f);
        // The nose tip and the cheeks redder, as blood shows through thin skin.
        const float red = (1 - hair) * std::max({gauss(pos, nose, 0.012f), gauss(pos, cheek_r, 0.02f), gauss(pos, cheek_l, 0.02f)});
        alb = alb.cwiseProduct(Vec3(1 + o.redness * red, 1 - 0.5f * o.redness * red, 1 - 0.5f * o.redness * red));
        // Pores; the brows as strands (long across, thin up and down).
        const float pore = noise(seed + 3, pos / 0.0005f);
        alb *= 1 + o.pores * pore;
        alb *= 1 + o.strands * hair * noise(seed + 4, Vec3(pos.x() / 0.004f, pos.y() / 0.00035f, pos.z() / 0.004f));
        colour[k] = alb.cwiseMax(Vec3::Zero()).cwiseMin(Vec3::Ones());
        relief[k] = 0.7f * pore + 0.3f * noise(seed + 5, pos / 0.0015f);
        covered[k] = 1;
      }
    }
  }
  // Texels no triangle covers take their covered neighbours' mean, ring by
  // ring, so that bilinear taps and the mip levels never reach a black texel.
  Vec3 mean = Vec3::Zero();
  size_t count = 0;
  for (size_t k = 0; k < texels; ++k) {
    if (covered[k]) {
      mean += colour[k];
      ++count;
    }
  }
  mean /= float(std::max<size_t>(count, 1));
  for (int ring = 0; ring < 8; ++ring) {
    std::vector<uint8_t> next = covered;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const size_t k = size_t(y) * size_t(w) + size_t(x);
        if (covered[k]) continue;
        Vec3 sum = Vec3::Zero();
        float r = 0;
        int m = 0;
        for (const auto& [dx, dy] : {std::pair{-1, 0}, {1, 0}, {0, -1}, {0, 1}}) {
          const int nx = (x + dx + w) % w, ny = y + dy;
          if (ny < 0 || ny >= h) continue;
          const size_t j = size_t(ny) * size_t(w) + size_t(nx);
          if (!covered[j]) continue;
          sum += colour[j];
          r += relief[j];
          ++m;
        }
        if (m == 0) continue;
        colour[k] = sum / float(m);
        relief[k] = r / float(m);
        next[k] = 1;
      }
    }
    covered = std::move(next);
  }
  Image base(w, h), normal(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const size_t k = size_t(y) * size_t(w) + size_t(x);
      const Vec3 col = covered[k] ? colour[k] : mean;
      for (int ch = 0; ch < 3; ++ch) base.at(x, y)[ch] = render::encode_srgb(col[ch]);
      // The relief's slope: +x along u, the map's +Y up the image (against +v).
      auto height_at = [&](int xx, int yy) {
        const size_t j = size_t(std::clamp(yy, 0, h - 1)) * size_t(w) + size_t((xx + w) % w);
        return covered[j] ? relief[j] : 0.0f;
      };
      const Vec3 nm = Vec3(-o.relief * 0.5f * (height_at(x + 1, y) - height_at(x - 1, y)),
                           o.relief * 0.5f * (height_at(x, y + 1) - height_at(x, y - 1)), 1)
                          .normalized();
      for (int ch = 0; ch < 3; ++ch) {
        normal.at(x, y)[ch] = static_cast<uint8_t>(std::lround(std::clamp((nm[ch] * 0.5f + 0.5f) * 255.0f, 0.0f, 255.0f)));
      }
    }
  }
  out.textures = {{"image/png", encode_png(base)}, {"image/png", encode_png(normal)}};
  for (VertexRange& p : out.parts) {
    if (!is_skin(p.name)) continue;
    p.base_color_texture = 0;
    p.normal_texture = 1;
  }
  out.validate();
  return out;
}

}  // namespace fxr::rig
