// An ICT-FaceKit archive, as `fxr character import --ict FILE` reads it.
#include "core/ict_import.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = fxr::fuzz::input_file(data, size, "ict-facekit.tar.xz");
  fxr::fuzz::load([&] { fxr::import_ict(file, fxr::parse_identity("neutral"), false); });
  return 0;
}
