#pragma once
// `fxr character import|info`.
#include <CLI/CLI.hpp>
#include <memory>

namespace fxr::cli {

// Registers the subcommands on `app`; holds the storage their flags bind to,
// so it must outlive parsing.
class CharacterCommands {
 public:
  explicit CharacterCommands(CLI::App& app);
  ~CharacterCommands();

 private:
  struct Args;
  std::unique_ptr<Args> args_;
};

}  // namespace fxr::cli
