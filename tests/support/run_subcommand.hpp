#pragma once
/// Runs one `tribors` subcommand in-process, for the tests of a command's options, output and
/// errors without a child process. (CLI11 is only in run_subcommand.cpp: the tests that use this
/// need not compile its header.)

#include <string>

namespace CLI {
class App;
}  // namespace CLI

namespace tribors::test {

/// `add` (AddRenderCommand, ...) registers the subcommand on a fresh CLI::App, which parses
/// `args` (the subcommand's name first). Returns "" on success, else the error message (a
/// CLI::ParseError's, such as BadOption's, or an InputError's). With `out` / `err` given, what
/// the command printed on stdout / stderr is captured into them. (A sanitizer report while
/// stderr is captured goes into the capture and is lost if the sanitizer halts the process: the
/// test then stops without a word. Set the sanitizer's log_path to see it.)
std::string RunSubcommand(void (*add)(CLI::App&), const std::string& args,
                          std::string* out = nullptr, std::string* err = nullptr);

}  // namespace tribors::test
