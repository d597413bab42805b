#pragma once
// `fxr datagen`, `fxr datagen merge`, `fxr dataset info|show`.
#include <CLI/CLI.hpp>
#include <memory>

namespace fxr::cli {

// Registers the subcommands on `app`; holds the storage their flags bind to,
// so it must outlive parsing.
class DataCommands {
 public:
  explicit DataCommands(CLI::App& app);
  ~DataCommands();

 private:
  struct Args;
  std::unique_ptr<Args> args_;
};

}  // namespace fxr::cli
