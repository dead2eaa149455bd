#pragma once
/// tribors-cell's log: one line per event on stderr (results on stdout), printf-style, formatted
/// into a fixed buffer and written with one write(2): no allocation, safe on the hot path, and
/// journald keeps each line whole. Levels: error < warn < info < debug.
///
/// Keep each format to at most 14 conversions: once any library in the process registers a
/// printf handler (one of OpenCV's codec dependencies does), glibc formats every call on its
/// positional path, whose specification buffer on the stack holds 14; a 15th makes it malloc
/// (cell_alloc_test caught it). Format a longer line in parts (snprintf into a local buffer,
/// then "%s").

#include <cstdarg>
#include <string_view>

namespace tribors::cell {

enum class LogLevel : int { kError = 0, kWarn = 1, kInfo = 2, kDebug = 3 };

/// "error", "warn", "info" or "debug"; false for anything else.
bool ParseLogLevel(std::string_view name, LogLevel* level);
void SetLogLevel(LogLevel level);

void LogError(const char* format, ...) __attribute__((format(printf, 1, 2)));
void LogWarn(const char* format, ...) __attribute__((format(printf, 1, 2)));
void LogInfo(const char* format, ...) __attribute__((format(printf, 1, 2)));
void LogDebug(const char* format, ...) __attribute__((format(printf, 1, 2)));
/// A result line on stdout (not filtered by level; enabled by logging.results).
void LogResult(const char* format, ...) __attribute__((format(printf, 1, 2)));

}  // namespace tribors::cell
