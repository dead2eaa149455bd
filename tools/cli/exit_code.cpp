#include "tools/cli/commands.hpp"

namespace tribors::tools {
namespace {
int g_exit_code = 0;
}
void SetExitCode(int code) {
  g_exit_code = code;
}
int ExitCode() {
  return g_exit_code;
}
}  // namespace tribors::tools
