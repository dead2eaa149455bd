#pragma once
/// Runs a command line through the shell for the CLI and service tests: exit code, stdout and
/// stderr (stderr goes through a file in the test's scratch directory). Header-only.

#include <sys/wait.h>

#include <array>
#include <atomic>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "tests/support/test_paths.hpp"

namespace tribors::test {

struct CommandRun {
  int exit_code = -1;  ///< -1 when the command could not run or died by a signal
  std::string out;     ///< stdout
  std::string err;     ///< stderr
};

inline CommandRun RunCommand(const std::string& command) {
  static std::atomic<int> serial{0};
  const std::string err_file = TempDir() + "/stderr_" + std::to_string(serial++) + ".txt";
  const std::string cmd = command + " 2>" + err_file;
  CommandRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0)
    r.out.append(buf.data(), n);
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream f(err_file);
  std::stringstream ss;
  ss << f.rdbuf();
  r.err = ss.str();
  return r;
}

#ifdef TRIBORS_CLI
/// `tribors ARGS`.
inline CommandRun Tribors(const std::string& args) {
  return RunCommand(std::string(TRIBORS_CLI) + " " + args);
}
#endif

}  // namespace tribors::test
