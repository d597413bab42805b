// A dataset (`--data FILE.h5`), as train, predict and info read it.
#include "core/dataset.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = fxr::fuzz::input_file(data, size, "dataset.h5");
  fxr::fuzz::load([&] { fxr::read_dataset(file); });
  return 0;
}
