#include "tests/support/run_subcommand.hpp"

#include <gtest/gtest.h>

#include <CLI/CLI.hpp>

#include "tools/common/error.hpp"

namespace tribors::test {

std::string RunSubcommand(void (*add)(CLI::App&), const std::string& args, std::string* out,
                          std::string* err) {
  CLI::App app;
  add(app);
  if (out) testing::internal::CaptureStdout();
  if (err) testing::internal::CaptureStderr();
  std::string error;
  try {
    app.parse(args, false);
  } catch (const CLI::ParseError& e) {
    error = e.what();
  } catch (const tools::InputError& e) {
    error = e.what();
  }
  if (out) *out = testing::internal::GetCapturedStdout();
  if (err) *err = testing::internal::GetCapturedStderr();
  return error;
}

}  // namespace tribors::test
