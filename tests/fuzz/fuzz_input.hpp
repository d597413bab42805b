#pragma once
// What every fuzz target shares. fxr's loaders read files, so the input is
// written to a per-process scratch folder first. The contract under test: a
// loader returns, or throws fxr::Error (one clear line for the user). Any
// other exception escapes the target and libFuzzer reports it as a finding, as
// it does crashes, sanitizer reports, leaks, hangs and runaway memory.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "core/error.hpp"

namespace fxr::fuzz {

// Removed when the process exits normally (a crash leaves it for a look).
class Scratch {
 public:
  Scratch() : dir_(std::filesystem::temp_directory_path() / "fxr-fuzz") {
    dir_ += std::to_string(getpid());
    std::filesystem::create_directories(dir_);
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  Scratch(const Scratch&) = delete;
  Scratch& operator=(const Scratch&) = delete;
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
};

inline const std::filesystem::path& scratch() {
  static const Scratch s;
  return s.dir();
}

inline std::string_view text(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

inline void write(const std::filesystem::path& path, std::string_view bytes) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// The input as scratch()/name.
inline std::filesystem::path input_file(const uint8_t* data, size_t size, const std::string& name) {
  const auto path = scratch() / name;
  write(path, text(data, size));
  return path;
}

// Runs a loader; its fxr::Error is the expected answer to bad input.
template <class F>
void load(F&& f) {
  try {
    f();
  } catch (const Error&) {
  }
}

}  // namespace fxr::fuzz
