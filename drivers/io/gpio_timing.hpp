#pragma once
/// The timing logic of the GPIO driver, free of kernel devices so it can be unit-tested: the
/// trigger debouncer and the PASS/REJECT pulse timer. Times are [ns] of one steady clock (the
/// driver uses std::chrono::steady_clock, i.e. CLOCK_MONOTONIC, which is also the clock of the
/// kernel's GPIO event timestamps). Neither class allocates or locks; each is used by one thread.

#include <cstdint>
#include <limits>

#include "drivers/io/gpio.hpp"

namespace tribors::io {

/// "No deadline": the value of deadline_ns() when nothing is pending.
inline constexpr std::int64_t kNoDeadlineNs = std::numeric_limits<std::int64_t>::max();

/// Debounces one input line from samples of its physical (raw) level.
///
/// A change of the raw level opens a window of `debounce_ns`; every further change inside the
/// window restarts it. When a sample at or after the window's end (the driver re-reads the line
/// at deadline_ns()) still shows the level of the last change, the window settles:
///  * level differs from the debounced level: the edge is accepted (rising/falling after
///    active_low is applied) and counted in triggers() if it matches `edge`;
///  * level equals the debounced level (a glitch that returned): the edge is discarded.
/// Every discarded change is one bounce, so once settled, changes seen = accepted() + bounces().
/// With debounce_ns == 0 every change is accepted at once.
/// Samples with the level already known (no change) only advance time; sample times are taken
/// as non-decreasing (an earlier time is clamped to the latest one seen).
class Debouncer {
 public:
  enum class Edge : std::uint8_t { kNone, kRising, kFalling };  ///< logical (after active_low)

  /// `initial_raw`: the physical level when monitoring starts (it is the debounced level).
  Debouncer(std::int64_t debounce_ns, GpioEdge edge, bool active_low, bool initial_raw);

  /// Feeds one sample: an edge event (its new level) or a re-read of the line. Returns the edge
  /// accepted by this sample, if any (counted in triggers() only when it matches `edge`).
  Edge Update(std::int64_t t_ns, bool raw_level);

  /// When the line must be re-read to settle a pending change; kNoDeadlineNs if none.
  [[nodiscard]] std::int64_t deadline_ns() const {
    return pending_ ? since_ns_ + debounce_ns_ : kNoDeadlineNs;
  }
  [[nodiscard]] bool pending() const { return pending_; }
  /// Debounced logical level (true = active, after active_low).
  [[nodiscard]] bool level() const { return stable_raw_ != active_low_; }
  /// True when an accepted logical edge counts as a trigger for `edge`.
  [[nodiscard]] bool Matches(Edge accepted) const;

  [[nodiscard]] std::uint64_t accepted() const { return accepted_; }  ///< both directions
  [[nodiscard]] std::uint64_t triggers() const { return triggers_; }  ///< accepted, matching
  [[nodiscard]] std::uint64_t bounces() const { return bounces_; }    ///< discarded changes

 private:
  Edge Settle();

  std::int64_t debounce_ns_;
  GpioEdge edge_;
  bool active_low_;
  bool stable_raw_;            ///< debounced physical level
  bool last_raw_;              ///< last physical level seen
  bool pending_ = false;       ///< a change of last_raw_ awaits its window's end
  std::int64_t since_ns_ = 0;  ///< time of the pending change
  std::int64_t latest_ns_ = std::numeric_limits<std::int64_t>::min();
  std::uint64_t accepted_ = 0;
  std::uint64_t triggers_ = 0;
  std::uint64_t bounces_ = 0;
};

/// A retriggerable pulse of fixed width: Start() makes it active until start + width (a Start()
/// during a pulse restarts the width from the new start, so two quick pulses merge into one).
class PulseTimer {
 public:
  PulseTimer() = default;
  explicit PulseTimer(std::int64_t width_ns) : width_ns_(width_ns) {}
  void Start(std::int64_t now_ns) {
    active_ = true;
    end_ns_ = now_ns + width_ns_;
  }
  /// Ends the pulse once `now_ns` has reached its end. Returns active().
  bool Update(std::int64_t now_ns) {
    if (active_ && now_ns >= end_ns_) active_ = false;
    return active_;
  }
  void Cancel() { active_ = false; }
  [[nodiscard]] bool active() const { return active_; }
  /// End of the running pulse; kNoDeadlineNs if none.
  [[nodiscard]] std::int64_t deadline_ns() const { return active_ ? end_ns_ : kNoDeadlineNs; }
  [[nodiscard]] std::int64_t width_ns() const { return width_ns_; }

 private:
  std::int64_t width_ns_ = 0;
  std::int64_t end_ns_ = 0;
  bool active_ = false;
};

}  // namespace tribors::io
