#pragma once
// Paths the build passes in, and the character the fixture imported.
#include <filesystem>
#include <functional>
#include <string>

#include "core/character.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/image.hpp"

namespace fxr::test {

inline const std::filesystem::path kIctArchive = FXR_ICT_ARCHIVE;
inline const std::filesystem::path kCharacterFile = FXR_TEST_CHARACTER;

inline std::filesystem::path tmp_dir() {
  std::filesystem::create_directories(FXR_TEST_TMP);
  return FXR_TEST_TMP;
}

// Loaded once per process (each test runs in its own process under ctest).
inline const Character& ict() {
  static const Character c = load_character(kCharacterFile);
  return c;
}

// A PNG of w x h: the left half (u < 0.5) `left`, the right half `right` (sRGB).
inline std::string halves_png(int w, int h, std::array<uint8_t, 3> left, std::array<uint8_t, 3> right) {
  Image img(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const auto& c = 2 * x < w ? left : right;
      std::copy(c.begin(), c.end(), img.at(x, y));
    }
  }
  return encode_png(img);
}

// ICT with planar texture coordinates (u = 0.5 + 2.5 x, v = 0.5 - 2.5 y: the
// face's subject's right in u < 0.5) and its face part drawn with `base`
// (and, when given, the normal map `normal`).
inline Character textured_ict(const std::string& base, const std::string& normal = "") {
  Character c = ict();
  for (const Vec3& p : c.neutral) c.uvs.emplace_back(0.5f + 2.5f * p.x(), 0.5f - 2.5f * p.y());
  c.textures.push_back({"image/png", base});
  if (!normal.empty()) c.textures.push_back({"image/png", normal});
  for (auto& part : c.parts) {
    if (part.name != "face") continue;
    part.base_color_texture = 0;
    if (!normal.empty()) part.normal_texture = 1;
  }
  return c;
}

// The message of the fxr::Error `f` throws, or "no error".
inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace fxr::test
