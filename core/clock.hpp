#pragma once
/// Time as core sees it: handed in by the caller (core never reads a clock of its own).

#include <cstdint>

namespace tribors {

class Clock {
 public:
  virtual ~Clock() = default;
  /// Monotonic time [ns].
  virtual std::int64_t NowNs() = 0;
};

/// A clock that never advances (tests, or callers without a time budget).
class FrozenClock final : public Clock {
 public:
  std::int64_t NowNs() override { return 0; }
};

}  // namespace tribors
