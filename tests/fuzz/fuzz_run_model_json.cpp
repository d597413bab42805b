// model.json of a run directory (`--model RUN`): the small real run kept in
// tests/fuzz/run/ with the input as its model.json.
#include "core/atomic_file.hpp"
#include "tests/fuzz/fuzz_input.hpp"
#include "train/run_meta.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fz = fxr::fuzz;
  const auto run = fz::scratch() / "run";
  static const bool made = [&] {
    fz::write(run / "split.json", fxr::read_file(std::filesystem::path(FXR_FUZZ_RUN) / "split.json"));
    return true;
  }();
  (void)made;
  fz::write(run / "model.json", fz::text(data, size));
  fz::load([&] { fxr::train::read_run_meta({run}); });
  return 0;
}
