// A regions file (train config's regions:, and the copy in model.json).
#include "tests/fuzz/fuzz_input.hpp"
#include "tests/fuzz/fuzz_names.hpp"
#include "train/regions.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string yaml(fxr::fuzz::text(data, size));
  fxr::fuzz::load([&] { fxr::train::parse_region_map(yaml, "regions.yaml", fxr::fuzz::ict_names()); });
  return 0;
}
