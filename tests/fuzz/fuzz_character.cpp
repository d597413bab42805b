// A character file (glTF binary or JSON), as `--character` reads it.
#include "core/gltf_io.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = fxr::fuzz::input_file(data, size, "character.glb");
  fxr::fuzz::load([&] { fxr::load_character(file); });
  return 0;
}
