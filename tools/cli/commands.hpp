#pragma once
/// Every `tribors` subcommand registers itself on the app here. A command's callback throws
/// InputError for bad input; main() turns it into `tribors: <message>` and a non-zero exit.

#include <CLI/CLI.hpp>

namespace tribors::tools {

void AddCadCommand(CLI::App& app);     // tools/cad/cad_command.cpp
void AddRenderCommand(CLI::App& app);  // tools/render/render_command.cpp
void AddLinesCommand(CLI::App& app);   // tools/cli/lines_command.cpp

/// Set by a command whose job ran but failed (exit kExitFailure).
void SetExitCode(int code);
int ExitCode();

}  // namespace tribors::tools
