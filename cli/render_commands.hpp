#pragma once
// `fxr render`: one picture, or the contact sheet.
#include <CLI/CLI.hpp>
#include <memory>

namespace fxr::cli {

// Registers the subcommands on `app`; holds the storage their flags bind to,
// so it must outlive parsing.
class RenderCommands {
 public:
  explicit RenderCommands(CLI::App& app);
  ~RenderCommands();

 private:
  struct Args;
  std::unique_ptr<Args> args_;
};

}  // namespace fxr::cli
