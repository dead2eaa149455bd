// tribors: the offline tool. One binary, one subcommand per job; `tribors --help` lists them.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <opencv2/core/utility.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <string>

#include "tools/cli/commands.hpp"
#include "tools/common/error.hpp"

int main(int argc, char** argv) {
  using namespace tribors::tools;
  CLI::App app{"tribors: find a known polyhedral part in a grey image (offline tools)", "tribors"};
  app.set_version_flag("--version", std::string("tribors ") + TRIBORS_VERSION);
  app.require_subcommand(1);
  app.fallthrough(false);
  // Our own one-line messages replace OpenCV's log output (e.g. imread's decoder warnings).
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  SetCommandLine(argc, argv);
  AddCadCommand(app);
  AddRenderCommand(app);
  AddLinesCommand(app);
  AddTrainCommand(app);
  AddDetectCommand(app);
  AddEvalCommand(app);
  AddCaptureCommand(app);
  AddRecordingCommand(app);
  AddRefineCommand(app);
  AddFeaturesCommand(app);
  AddCalibrateCommand(app);
  AddCalibrateCellCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // CLI11 reports an unknown first word as a missing subcommand; name the word instead.
    if (argc > 1 && argv[1][0] != '-' && app.get_subcommands().empty()) {
      std::fprintf(stderr, "tribors: unknown subcommand '%s' (see --help)\n", argv[1]);
      return kExitUsage;
    }
    std::fprintf(stderr, "tribors: %s (see --help)\n", e.what());
    return kExitUsage;
  } catch (const InputError& e) {
    std::fprintf(stderr, "tribors: %s\n", e.what());
    return kExitData;
  } catch (const cv::Exception& e) {
    std::fprintf(stderr, "tribors: OpenCV: %s\n", e.err.c_str());
    return kExitData;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tribors: %s\n", e.what());
    return kExitFailure;
  }
  return ExitCode();
}
