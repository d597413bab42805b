// A detector conventions file (`fxr conventions fit`, train's conventions:).
#include "tests/fuzz/fuzz_input.hpp"
#include "train/conventions.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = fxr::fuzz::input_file(data, size, "conventions.json");
  fxr::fuzz::load([&] { fxr::train::Conventions::load(file); });
  return 0;
}
