#include "firmware/log.hpp"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>

namespace tribors::cell {
namespace {

std::atomic<int> g_level{static_cast<int>(LogLevel::kInfo)};

void Write(int fd, const char* prefix, const char* format, va_list args) {
  char line[1024];
  int n = std::snprintf(line, sizeof line, "%s", prefix);
  if (n < 0) return;
  const int m =
      std::vsnprintf(line + n, sizeof line - static_cast<std::size_t>(n) - 1, format, args);
  if (m < 0) return;
  n += m;
  if (n > static_cast<int>(sizeof line) - 2) n = static_cast<int>(sizeof line) - 2;
  line[n++] = '\n';
  ssize_t off = 0;
  while (off < n) {
    const ssize_t w = ::write(fd, line + off, static_cast<std::size_t>(n - off));
    // A signal (tribors-cell's handlers have no SA_RESTART) while the journal's pipe is full
    // interrupts the write: try again, or the line is lost.
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return;  // a closed stderr is not our problem to solve here
    off += w;
  }
}

}  // namespace

bool ParseLogLevel(std::string_view name, LogLevel* level) {
  static constexpr std::string_view kNames[] = {"error", "warn", "info", "debug"};
  for (int i = 0; i < 4; ++i)
    if (name == kNames[i]) {
      *level = static_cast<LogLevel>(i);
      return true;
    }
  return false;
}

void SetLogLevel(LogLevel level) {
  g_level.store(static_cast<int>(level));
}

#define TRIBORS_LOG_FUNCTION(Name, level, fd, prefix)                              \
  void Name(const char* format, ...) {                                             \
    if (g_level.load(std::memory_order_relaxed) < static_cast<int>(level)) return; \
    va_list args;                                                                  \
    va_start(args, format);                                                        \
    Write(fd, prefix, format, args);                                               \
    va_end(args);                                                                  \
  }

TRIBORS_LOG_FUNCTION(LogError, LogLevel::kError, 2, "tribors-cell: error: ")
TRIBORS_LOG_FUNCTION(LogWarn, LogLevel::kWarn, 2, "tribors-cell: warning: ")
TRIBORS_LOG_FUNCTION(LogInfo, LogLevel::kInfo, 2, "tribors-cell: ")
TRIBORS_LOG_FUNCTION(LogDebug, LogLevel::kDebug, 2, "tribors-cell: debug: ")
TRIBORS_LOG_FUNCTION(LogResult, LogLevel::kError, 1, "")
#undef TRIBORS_LOG_FUNCTION

}  // namespace tribors::cell
