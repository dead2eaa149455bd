#pragma once
/// GPIO for the cell (libgpiod 1.6): a trigger input and the outputs READY, BUSY, PASS, REJECT
/// and FAULT. Backend "none" when the cell has no GPIO (every call succeeds and does nothing).
///
/// libgpiod 1.6 has no debounce: the driver's thread waits for edge events on the trigger line
/// and accepts an edge only when the line has kept its new level for `debounce_us` (checked by
/// re-reading the value after the debounce interval; bounces inside it are discarded). Accepted
/// edges increment ControlInbox::gpio_triggers. The same thread ends PASS/REJECT pulses on time,
/// so the loop never sleeps for a pulse. Set()/Pulse() are called by the loop, are lock-free and
/// do not allocate (they post to the thread through atomics).

#include <cstdint>
#include <memory>
#include <string>

#include "drivers/io/cell_state.hpp"

namespace tribors::io {

enum class GpioOutput : std::uint8_t { kReady = 0, kBusy, kPass, kReject, kFault, kCount };
const char* ToString(GpioOutput output);

/// One line: by offset (>= 0) or by name (gpiod_chip_find_line); empty name and offset -1 =
/// not connected.
struct GpioLineConfig {
  int offset = -1;
  std::string name;
  bool active_low = false;
  [[nodiscard]] bool connected() const { return offset >= 0 || !name.empty(); }
};

enum class GpioEdge : std::uint8_t { kRising, kFalling, kBoth };

struct GpioOptions {
  std::string backend = "none";    ///< "none" or "gpiod"
  std::string chip = "gpiochip0";  ///< name, path (/dev/gpiochip0) or number
  std::string consumer = "tribors-cell";
  GpioLineConfig trigger;
  GpioEdge trigger_edge = GpioEdge::kRising;  ///< after active_low is applied
  int debounce_us = 1000;                     ///< [us] 0..1,000,000
  GpioLineConfig outputs[static_cast<int>(GpioOutput::kCount)];
  int pulse_ms = 20;  ///< [ms] PASS/REJECT pulse width, 1..10,000
  bool IsValid(std::string* error) const;
};

class Gpio {
 public:
  /// `state` must outlive the driver.
  Gpio(const GpioOptions& options, CellState& state);
  ~Gpio();  ///< Stop()s, outputs to inactive
  Gpio(const Gpio&) = delete;
  Gpio& operator=(const Gpio&) = delete;

  /// Opens the chip, requests the lines (outputs start inactive) and starts the thread.
  /// 0 or -errno; reason() names the chip/line on failure.
  int Start();
  void Stop();
  /// Level outputs (READY, BUSY, FAULT; PASS/REJECT too, for level use).
  void Set(GpioOutput output, bool active);
  /// Activates `output` for options.pulse_ms (PASS, REJECT; see cut_pulses() for pulses that
  /// come within pulse_ms of each other).
  void Pulse(GpioOutput output);
  [[nodiscard]] const char* reason() const;
  [[nodiscard]] std::uint64_t triggers() const;  ///< accepted trigger edges
  [[nodiscard]] std::uint64_t bounces() const;   ///< edges discarded by the debounce
  /// Pulses the PLC did not see as pulses of their own: a Pulse() while the same line's pulse
  /// still runs restarts it (the two merge), and one on PASS ends a running REJECT pulse at once
  /// and vice versa (the lines are never active together; the newer result wins). Results come
  /// faster than pulse_ms when this grows.
  [[nodiscard]] std::uint64_t cut_pulses() const;
  /// 0, or -errno of the running thread's latest failure (reading the trigger, setting an
  /// output; e.g. -ENODEV when the chip went away). Failed output writes are retried.
  [[nodiscard]] int error() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tribors::io
