#pragma once
/// Errors of the offline tools: one line, naming the file/option/value and what was expected.
/// The CLI prints `tribors: <message>` and exits with kExitUsage or kExitData.

#include <stdexcept>
#include <string>

namespace tribors::tools {

/// Bad input from outside (a file, an option value). what() is the full one-line message.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// `file:line: message` (line omitted when 0).
std::string Where(const std::string& file, int line, const std::string& message);

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;  ///< the job ran but its result is a failure (e.g. target missed)
constexpr int kExitUsage = 2;    ///< bad command line
constexpr int kExitData = 3;     ///< bad input file or data

}  // namespace tribors::tools
