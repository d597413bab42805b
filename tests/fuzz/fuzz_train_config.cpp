// A training config (`fxr train --config`), parsed and validated.
#include "tests/fuzz/fuzz_input.hpp"
#include "train/train_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = fxr::fuzz::input_file(data, size, "train.yaml");
  fxr::fuzz::load([&] { fxr::train::validate(fxr::train::load_train_config(file)); });
  return 0;
}
