#include "tools/cli/commands.hpp"

namespace tribors::tools {
namespace {
int g_exit_code = 0;
std::string g_command_line;
}  // namespace

void SetExitCode(int code) {
  g_exit_code = code;
}
int ExitCode() {
  return g_exit_code;
}

void SetCommandLine(int argc, char** argv) {
  g_command_line.clear();
  for (int i = 0; i < argc; ++i) {
    if (i) g_command_line += ' ';
    g_command_line += argv[i];
  }
}
const std::string& CommandLine() {
  return g_command_line;
}

}  // namespace tribors::tools
