// A Reasonable Array file (datagen's and retarget's reasonable:), loaded and
// applied to a set of weights.
#include "datagen/reasonable.hpp"
#include "tests/fuzz/fuzz_input.hpp"
#include "tests/fuzz/fuzz_names.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = fxr::fuzz::input_file(data, size, "reasonable.yaml");
  fxr::fuzz::load([&] {
    const auto a = fxr::datagen::ReasonableArray::load(file, fxr::fuzz::ict_names());
    std::vector<float> w(a.size(), 0.5f);
    a.apply(w);
  });
  return 0;
}
