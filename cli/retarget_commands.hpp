#pragma once
// `fxr retarget` and `fxr evaluate`.
#include <CLI/CLI.hpp>
#include <memory>

namespace fxr::cli {

// Registers the subcommands on `app`; holds the storage their flags bind to.
class RetargetCommands {
 public:
  explicit RetargetCommands(CLI::App& app);
  ~RetargetCommands();

 private:
  struct Args;
  std::unique_ptr<Args> args_;
};

}  // namespace fxr::cli
