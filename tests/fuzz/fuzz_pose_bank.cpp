// A pose bank (datagen's pose.bank CSV, as `fxr poses` writes it).
#include "datagen/pose_bank.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = fxr::fuzz::input_file(data, size, "poses.csv");
  fxr::fuzz::load([&] { fxr::datagen::read_pose_bank(file); });
  return 0;
}
