#pragma once
/// Every `tribors` subcommand registers itself on the app here. A command's callback throws
/// InputError for bad input; main() turns it into `tribors: <message>` and a non-zero exit.

#include <string>

namespace CLI {
class App;
}  // namespace CLI

namespace tribors::tools {

void AddCadCommand(CLI::App& app);            // tools/cad/cad_command.cpp
void AddRenderCommand(CLI::App& app);         // tools/render/render_command.cpp
void AddLinesCommand(CLI::App& app);          // tools/cli/lines_command.cpp
void AddTrainCommand(CLI::App& app);          // tools/cli/train_command.cpp (train, model info)
void AddDetectCommand(CLI::App& app);         // tools/cli/detect_command.cpp
void AddEvalCommand(CLI::App& app);           // tools/cli/eval_command.cpp
void AddCaptureCommand(CLI::App& app);        // tools/capture/capture_command.cpp
void AddRecordingCommand(CLI::App& app);      // tools/capture/recording_command.cpp (info, export)
void AddRefineCommand(CLI::App& app);         // tools/cli/refine_command.cpp
void AddFeaturesCommand(CLI::App& app);       // tools/cli/features_command.cpp (info)
void AddCalibrateCommand(CLI::App& app);      // tools/cli/calibrate_command.cpp
void AddCalibrateCellCommand(CLI::App& app);  // tools/cli/calibrate_cell_command.cpp

/// Set by a command whose job ran but failed (exit kExitFailure).
void SetExitCode(int code);
int ExitCode();

/// The command line as invoked (for provenance in written files).
void SetCommandLine(int argc, char** argv);
const std::string& CommandLine();

}  // namespace tribors::tools
