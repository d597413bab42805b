// fxr: the single command-line entry point. Subcommands are thin: they parse
// flags, call the modules and report errors as one line with a non-zero exit.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>

#include "cli/character_commands.hpp"
#include "cli/data_commands.hpp"
#include "cli/render_commands.hpp"
#include "cli/retarget_commands.hpp"
#include "cli/train_commands.hpp"
#include "core/error.hpp"

int main(int argc, char** argv) {
  CLI::App app{"fxr: facial-expression retargeting from a single character.\n"
               "Import a rigged character, render it (Embree or headless Blender), generate a\n"
               "synthetic dataset, train a landmarks-to-blendshapes network, export it to ONNX,\n"
               "and drive the character from a video, a camera, a stream or photos (retarget,\n"
               "evaluate, view)."};
  app.require_subcommand(1);
  // Log lines go to stderr; stdout carries only data (`character info --names`).
  spdlog::set_default_logger(spdlog::stderr_color_mt("fxr"));
  spdlog::set_pattern("[%H:%M:%S] %v");

  const fxr::cli::CharacterCommands character_commands(app);
  const fxr::cli::RenderCommands render_commands(app);
  const fxr::cli::DataCommands data_commands(app);
  const fxr::cli::TrainCommands train_commands(app);
  const fxr::cli::RetargetCommands retarget_commands(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    // Exit 1 like every other user error; the help to read is the command's.
    std::string command = "fxr";
    for (const CLI::App* c = &app; !c->get_subcommands().empty();) {
      c = c->get_subcommands().front();
      command += " " + c->get_name();
    }
    std::fprintf(stderr, "fxr: error: %s (see %s --help)\n", e.what(), command.c_str());
    return 1;
  } catch (const fxr::Error& e) {
    std::fprintf(stderr, "fxr: error: %s\n", e.what());
    return 1;
  } catch (const fxr::InternalError& e) {
    std::fprintf(stderr, "fxr: internal error (a bug in fxr; please report it): %s\n", e.what());
    return 70;  // EX_SOFTWARE
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fxr: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
