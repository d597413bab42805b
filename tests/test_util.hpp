#pragma once
// Paths the build passes in, and the character the fixture imported.
#include <filesystem>
#include <functional>
#include <string>

#include "core/character.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"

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
