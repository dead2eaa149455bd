// tribors: the offline tool. One binary, one subcommand per job; `tribors --help` lists them.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <opencv2/core/utility.hpp>

#include "tools/cli/commands.hpp"
#include "tools/common/error.hpp"

int main(int argc, char** argv) {
  using namespace tribors::tools;
  CLI::App app{"tribors: find a known polyhedral part in a grey image (offline tools)", "tribors"};
  app.set_version_flag("--version", std::string("tribors ") + TRIBORS_VERSION);
  app.require_subcommand(1);
  app.fallthrough(false);
  AddCadCommand(app);
  AddRenderCommand(app);
  AddLinesCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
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
