#pragma once
// `fxr train`, `fxr predict`, `fxr ablate [domain]`.
#include <CLI/CLI.hpp>
#include <memory>

namespace fxr::cli {

// Registers the subcommands on `app`; holds the storage their flags bind to.
class TrainCommands {
 public:
  explicit TrainCommands(CLI::App& app);
  ~TrainCommands();

 private:
  struct Args;
  std::unique_ptr<Args> args_;
};

}  // namespace fxr::cli
