#pragma once
/// The steady clock the sources pace and stamp with: CLOCK_MONOTONIC in nanoseconds (the clock
/// V4L2 buffer timestamps use). No allocation.

#include <cstdint>

namespace tribors::camera {

/// [ns] CLOCK_MONOTONIC now.
std::int64_t MonotonicNs();
/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (returns at once when it has passed).
void SleepUntilNs(std::int64_t deadline_ns);

}  // namespace tribors::camera
