// A render config (`fxr render --config`, datagen's render: file).
#include "render/render_config.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = fxr::fuzz::input_file(data, size, "render.yaml");
  fxr::fuzz::load([&] { fxr::render::load_render_config(file); });
  return 0;
}
