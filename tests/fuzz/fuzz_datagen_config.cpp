// A datagen config (`fxr datagen --config`), parsed and validated.
#include "datagen/config.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = fxr::fuzz::input_file(data, size, "datagen.yaml");
  fxr::fuzz::load([&] { fxr::datagen::validate(fxr::datagen::load_datagen_config(file)); });
  return 0;
}
