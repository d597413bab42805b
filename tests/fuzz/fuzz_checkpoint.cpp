// A run's checkpoint (best.pt, last.pt): the bytes through the loader Model
// and --resume use, then every tensor read by name as loading a network
// does. C++17, like train/checkpoint.cpp.
#include <torch/serialize/input-archive.h>

#include "tests/fuzz/fuzz_input.hpp"
#include "train/checkpoint.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(fxr::fuzz::text(data, size));
  fxr::fuzz::load([&] {
    torch::serialize::InputArchive a;
    fxr::train::load_archive_bytes(a, bytes, "best.pt");
    try {  // as train/run_dir.cpp's load_net: torch's errors there are the file's
      for (const auto& key : a.keys()) {
        at::Tensor t;
        if (!a.try_read(key, t)) {
          torch::serialize::InputArchive sub;
          a.try_read(key, sub);
        }
      }
    } catch (const std::exception&) {
    }
  });
  return 0;
}
