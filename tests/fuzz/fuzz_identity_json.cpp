// An ICT identity coefficient file (`--identity FILE.json`).
#include "core/ict_import.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = fxr::fuzz::input_file(data, size, "identity.json");
  fxr::fuzz::load([&] { fxr::identity_coefficients(fxr::parse_identity(file.string())); });
  return 0;
}
