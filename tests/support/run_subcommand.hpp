#pragma once
/// Runs one `tribors` subcommand in-process, for the tests of a command's options, output and
/// errors without a child process.

#include <gtest/gtest.h>

#include <CLI/CLI.hpp>
#include <string>

#include "tools/common/error.hpp"

namespace tribors::test {

/// `add` (AddRenderCommand, ...) registers the subcommand on a fresh CLI::App, which parses
/// `args` (the subcommand's name first). Returns "" on success, else the error message (a
/// CLI::ParseError's, such as BadOption's, or an InputError's). With `out` / `err` given, what
/// the command printed on stdout / stderr is captured into them. (A sanitizer report while
/// stderr is captured goes into the capture and is lost if the sanitizer halts the process: the
/// test then stops without a word. Set the sanitizer's log_path to see it.)
inline std::string RunSubcommand(void (*add)(CLI::App&), const std::string& args,
                                 std::string* out = nullptr, std::string* err = nullptr) {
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
