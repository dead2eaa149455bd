#include "drivers/io/gpio.hpp"

#include <gpiod.h>
#include <poll.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <string>
#include <thread>

#include "drivers/io/gpio_timing.hpp"

namespace tribors::io {
namespace {

constexpr int kOutputs = static_cast<int>(GpioOutput::kCount);
constexpr const char* kOutputNames[kOutputs] = {"ready", "busy", "pass", "reject", "fault"};
/// The thread wakes at least this often (to notice Stop() even if the wake-up write was lost).
constexpr std::int64_t kMaxWaitNs = 50'000'000;
/// Trigger events read per read() call (the kernel queues up to 16 per line in uAPI v1).
constexpr unsigned kEventBatch = 16;

std::int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

/// The event's kernel timestamp is CLOCK_MONOTONIC (uAPI v1 since Linux 5.7), the clock of
/// std::chrono::steady_clock. A timestamp from another clock (older kernels used the real-time
/// clock) or from the future is replaced by the read time.
std::int64_t EventTimeNs(const gpiod_line_event& event, std::int64_t now_ns) {
  const std::int64_t t =
      static_cast<std::int64_t>(event.ts.tv_sec) * 1'000'000'000 + event.ts.tv_nsec;
  if (t > now_ns || now_ns - t > 1'000'000'000) return now_ns;
  return t;
}

/// PASS for REJECT and REJECT for PASS (the two result lines), -1 for the others.
int OtherResultLine(int i) {
  if (i == static_cast<int>(GpioOutput::kPass)) return static_cast<int>(GpioOutput::kReject);
  if (i == static_cast<int>(GpioOutput::kReject)) return static_cast<int>(GpioOutput::kPass);
  return -1;
}

std::string Quote(const std::string& s) {
  return "\"" + s + "\"";
}

/// "5" or "\"PASS_OUT\"": how a line of the config is named in messages.
std::string LineLabel(const GpioLineConfig& line) {
  return line.offset >= 0 ? std::to_string(line.offset) : Quote(line.name);
}

}  // namespace

const char* ToString(GpioOutput output) {
  const int i = static_cast<int>(output);
  return i >= 0 && i < kOutputs ? kOutputNames[i] : "unknown";
}

bool GpioOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string message) {
    if (error) *error = std::move(message);
    return false;
  };
  if (backend != "none" && backend != "gpiod")
    return fail("gpio.backend: " + Quote(backend) + " is not one of none, gpiod");
  if (backend == "gpiod" && chip.empty())
    return fail("gpio.chip: is empty (backend gpiod needs a chip name, path or number)");
  if (trigger_edge != GpioEdge::kRising && trigger_edge != GpioEdge::kFalling &&
      trigger_edge != GpioEdge::kBoth)
    return fail("gpio.trigger_edge: " + std::to_string(static_cast<int>(trigger_edge)) +
                " is not one of rising, falling, both");
  if (debounce_us < 0 || debounce_us > 1'000'000)
    return fail("gpio.debounce_us: " + std::to_string(debounce_us) +
                " is out of range (0..1000000)");
  if (pulse_ms < 1 || pulse_ms > 10'000)
    return fail("gpio.pulse_ms: " + std::to_string(pulse_ms) + " is out of range (1..10000)");

  // The trigger first, then the outputs in GpioOutput order.
  const GpioLineConfig* lines[kOutputs + 1] = {&trigger};
  const char* fields[kOutputs + 1] = {"trigger"};
  for (int i = 0; i < kOutputs; ++i) {
    lines[i + 1] = &outputs[i];
    fields[i + 1] = kOutputNames[i];
  }
  for (int i = 0; i < kOutputs + 1; ++i) {
    const GpioLineConfig& line = *lines[i];
    const std::string field = std::string("gpio.") + fields[i];
    if (line.offset < -1)
      return fail(field + ".offset: " + std::to_string(line.offset) +
                  " is out of range (>= 0, or -1 = not connected)");
    if (line.offset >= 0 && !line.name.empty())
      return fail(field + ": both offset " + std::to_string(line.offset) + " and name " +
                  Quote(line.name) + " are given (give one)");
    for (int j = 0; j < i; ++j) {
      if (line.offset >= 0 && lines[j]->offset == line.offset)
        return fail(field + ".offset: " + std::to_string(line.offset) +
                    " is already used by gpio." + fields[j]);
      if (!line.name.empty() && lines[j]->name == line.name)
        return fail(field + ".name: " + Quote(line.name) + " is already used by gpio." + fields[j]);
    }
  }
  return true;
}

struct Gpio::Impl {
  Impl(const GpioOptions& o, CellState& s) : options(o), state(s), gpiod(o.backend == "gpiod") {}

  int Start();
  void Stop();
  void Run(bool initial_raw);
  void Close();
  void Wake();
  /// Finds the line `config` on the open chip; nullptr with `reason` set on failure.
  gpiod_line* FindLine(const char* field, const GpioLineConfig& config, int* err);
  int Fail(int err, std::string message) {
    reason = std::move(message);
    Close();
    return -err;
  }
  void RecordError(int err) { error.store(-err, std::memory_order_relaxed); }
  void CountTrigger(const Debouncer& debouncer, Debouncer::Edge edge);

  const GpioOptions options;
  CellState& state;
  const bool gpiod;
  std::string reason;
  std::string chip_name;

  // Owned by the thread while it runs, by the caller of Start()/Stop() otherwise.
  gpiod_chip* chip = nullptr;
  gpiod_line* trigger = nullptr;
  gpiod_line* outputs[kOutputs] = {};
  std::thread thread;

  // Posted by Set()/Pulse() (any thread), applied by the driver's thread.
  std::atomic<bool> requested[kOutputs] = {};
  std::atomic<std::uint32_t> pulses[kOutputs] = {};
  std::uint32_t pulses_at_start[kOutputs] = {};  ///< pulses[] when Start() launched the thread
  std::atomic<int> wake_fd{-1};
  std::atomic<bool> stop{false};

  // Published by the driver's thread.
  std::atomic<std::uint64_t> triggers{0};
  std::atomic<std::uint64_t> bounces{0};
  std::atomic<std::uint64_t> cut_pulses{0};
  std::atomic<int> error{0};
};

gpiod_line* Gpio::Impl::FindLine(const char* field, const GpioLineConfig& config, int* err) {
  const std::string where = std::string("gpio.") + field + ": line " + LineLabel(config);
  gpiod_line* line = nullptr;
  if (config.offset >= 0) {
    const unsigned count = gpiod_chip_num_lines(chip);
    if (static_cast<unsigned>(config.offset) >= count) {
      *err = ENOENT;
      reason =
          where + " not found on " + chip_name + " (it has " + std::to_string(count) + " lines)";
      return nullptr;
    }
    errno = 0;
    line = gpiod_chip_get_line(chip, static_cast<unsigned>(config.offset));
  } else {
    // Line names are not unique on every chip (libgpiod takes the first match): a name on two
    // lines is refused, as a wrong line driven is worse than none.
    const unsigned count = gpiod_chip_num_lines(chip);
    int first = -1;
    for (unsigned k = 0; k < count; ++k) {
      gpiod_line* l = gpiod_chip_get_line(chip, k);
      const char* n = l ? gpiod_line_name(l) : nullptr;
      if (!n || config.name != n) continue;
      if (first >= 0) {
        *err = EINVAL;
        reason = where + " is not unique on " + chip_name + " (lines " + std::to_string(first) +
                 " and " + std::to_string(k) + " have that name; give the offset instead)";
        return nullptr;
      }
      first = static_cast<int>(k);
      line = l;
    }
    errno = first >= 0 ? 0 : ENOENT;
  }
  if (!line) {
    *err = errno ? errno : ENOENT;
    reason = where + (*err == ENOENT ? " not found on " + chip_name
                                     : " on " + chip_name + ": " + std::strerror(*err));
    return nullptr;
  }
  // Two config entries (one by offset, one by name) may name the same line.
  const GpioLineConfig* others[kOutputs + 1] = {&options.trigger};
  gpiod_line* taken[kOutputs + 1] = {trigger};
  const char* names[kOutputs + 1] = {"trigger"};
  for (int i = 0; i < kOutputs; ++i) {
    others[i + 1] = &options.outputs[i];
    taken[i + 1] = outputs[i];
    names[i + 1] = kOutputNames[i];
  }
  for (int i = 0; i < kOutputs + 1; ++i) {
    if (taken[i] == line && others[i] != &config) {
      *err = EBUSY;
      reason = where + " on " + chip_name + " is the same line as gpio." + names[i];
      return nullptr;
    }
  }
  return line;
}

int Gpio::Impl::Start() {
  std::string invalid;
  if (!options.IsValid(&invalid)) {
    reason = invalid;
    return -EINVAL;
  }
  reason.clear();
  if (!gpiod || thread.joinable()) return 0;

  errno = 0;
  chip = gpiod_chip_open_lookup(options.chip.c_str());
  if (!chip) {
    const int err = errno ? errno : ENOENT;
    return Fail(err, "gpio: chip " + Quote(options.chip) + ": " + std::strerror(err));
  }
  chip_name = gpiod_chip_name(chip);
  const char* consumer = options.consumer.c_str();

  for (int i = 0; i < kOutputs; ++i) {
    const GpioLineConfig& config = options.outputs[i];
    if (!config.connected()) continue;
    int err = 0;
    gpiod_line* line = FindLine(kOutputNames[i], config, &err);
    if (!line) return Fail(err, reason);
    // Value 0 is the inactive level; with ACTIVE_LOW the kernel drives it high.
    const int flags = config.active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0;
    if (gpiod_line_request_output_flags(line, consumer, flags, 0) < 0) {
      err = errno;
      return Fail(err, std::string("gpio.") + kOutputNames[i] + ": line " + LineLabel(config) +
                           " on " + chip_name +
                           ": request as output failed: " + std::strerror(err));
    }
    outputs[i] = line;
  }

  bool initial_raw = false;
  if (options.trigger.connected()) {
    int err = 0;
    gpiod_line* line = FindLine("trigger", options.trigger, &err);
    if (!line) return Fail(err, reason);
    // Both edges, physical levels: the debouncer needs the returning edges and applies
    // active_low itself (Debouncer).
    if (gpiod_line_request_both_edges_events_flags(line, consumer, 0) < 0) {
      err = errno;
      return Fail(err, "gpio.trigger: line " + LineLabel(options.trigger) + " on " + chip_name +
                           ": request for edge events failed: " + std::strerror(err));
    }
    trigger = line;
    const int value = gpiod_line_get_value(line);
    if (value < 0) {
      err = errno;
      return Fail(err, "gpio.trigger: line " + LineLabel(options.trigger) + " on " + chip_name +
                           ": reading the value failed: " + std::strerror(err));
    }
    initial_raw = value != 0;
  }

  const int fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (fd < 0) {
    const int err = errno;
    return Fail(err, std::string("gpio: eventfd: ") + std::strerror(err));
  }
  wake_fd.store(fd, std::memory_order_release);
  stop.store(false, std::memory_order_relaxed);
  error.store(0, std::memory_order_relaxed);
  // Pulses asked for before Start() are stale; those after it count, even before the thread
  // runs (the snapshot is taken here, not on the thread).
  for (int i = 0; i < kOutputs; ++i)
    pulses_at_start[i] = pulses[i].load(std::memory_order_acquire);
  thread = std::thread(&Impl::Run, this, initial_raw);
  pthread_setname_np(thread.native_handle(), "tribors-gpio");
  return 0;
}

void Gpio::Impl::Stop() {
  if (thread.joinable()) {
    stop.store(true, std::memory_order_release);
    Wake();
    thread.join();
  }
  Close();
}

void Gpio::Impl::Close() {
  for (int i = 0; i < kOutputs; ++i) {
    gpiod_line*& line = outputs[i];
    if (!line) continue;
    // Inactive, except FAULT: a cell that stops is not working, and a PLC wired fail-safe
    // (FAULT active low) must read it as a fault, as it would a dead cell.
    gpiod_line_set_value(line, i == static_cast<int>(GpioOutput::kFault) ? 1 : 0);
    gpiod_line_release(line);
    line = nullptr;
  }
  if (trigger) {
    gpiod_line_release(trigger);
    trigger = nullptr;
  }
  if (chip) {
    gpiod_chip_close(chip);
    chip = nullptr;
  }
  const int fd = wake_fd.exchange(-1, std::memory_order_acq_rel);
  if (fd >= 0) close(fd);
}

void Gpio::Impl::Wake() {
  const int fd = wake_fd.load(std::memory_order_acquire);
  if (fd < 0) return;
  const std::uint64_t one = 1;
  const ssize_t n = write(fd, &one, sizeof one);  // EAGAIN (counter saturated) is fine
  (void)n;
}

void Gpio::Impl::CountTrigger(const Debouncer& debouncer, Debouncer::Edge edge) {
  if (edge != Debouncer::Edge::kNone && debouncer.Matches(edge)) {
    state.control.gpio_triggers.fetch_add(1, std::memory_order_acq_rel);
    triggers.store(debouncer.triggers(), std::memory_order_relaxed);
  }
  bounces.store(debouncer.bounces(), std::memory_order_relaxed);
}

// The one thread that touches the gpiod line objects while running. It sleeps in ppoll() on
// the trigger's event fd (what gpiod_line_event_wait() does) plus an eventfd that Set()/Pulse()
// write to, so outputs change without waiting for the timeout. The timeout is the time to the
// next deadline: the end of a pulse or of the debounce window, at most kMaxWaitNs.
void Gpio::Impl::Run(bool initial_raw) {
  Debouncer debouncer(static_cast<std::int64_t>(options.debounce_us) * 1000, options.trigger_edge,
                      options.trigger.active_low, initial_raw);
  PulseTimer timers[kOutputs];
  bool applied[kOutputs] = {};  // lines start inactive (requested with value 0)
  std::uint32_t seen[kOutputs];
  for (int i = 0; i < kOutputs; ++i) {
    timers[i] = PulseTimer(static_cast<std::int64_t>(options.pulse_ms) * 1'000'000);
    seen[i] = pulses_at_start[i];  // pulses before Start() are stale
  }
  pollfd fds[2] = {{wake_fd.load(std::memory_order_acquire), POLLIN, 0},
                   {trigger ? gpiod_line_event_get_fd(trigger) : -1, POLLIN, 0}};
  gpiod_line_event events[kEventBatch];

  // A result line (PASS, REJECT, FAULT) changes before BUSY falls and READY rises, so a PLC that
  // samples them on BUSY or READY sees the result already. The loop asks for the result first,
  // then BUSY, then READY; here READY and BUSY are read first and the result lines after them
  // (so a READY seen set comes with the result asked before it), and the lines are written the
  // other way round.
  static_assert(kOutputs == 5, "every output in kReadOrder");
  constexpr int kReadOrder[kOutputs] = {
      static_cast<int>(GpioOutput::kReady), static_cast<int>(GpioOutput::kBusy),
      static_cast<int>(GpioOutput::kPass), static_cast<int>(GpioOutput::kReject),
      static_cast<int>(GpioOutput::kFault)};
  while (!stop.load(std::memory_order_acquire)) {
    std::int64_t now = SteadyNowNs();
    // A trigger no longer watched (its chip went away) has no debounce window to wait for: with
    // a change pending, its deadline would stay in the past and ppoll() would spin.
    std::int64_t deadline = now + kMaxWaitNs;
    if (fds[1].fd >= 0) deadline = std::min(deadline, debouncer.deadline_ns());
    bool wanted[kOutputs] = {};
    for (const int i : kReadOrder) {
      if (!outputs[i]) continue;
      wanted[i] = requested[i].load(std::memory_order_acquire);
      const std::uint32_t p = pulses[i].load(std::memory_order_acquire);
      if (p != seen[i]) {
        // Pulses asked for since the last wake-up beyond the first, and a pulse still running,
        // merge into this one: each is a result the PLC does not see as a pulse of its own.
        std::uint64_t merged = p - seen[i] - 1;
        if (timers[i].Update(now)) ++merged;  // Update() returns whether it still runs
        seen[i] = p;
        timers[i].Start(now);
        // PASS and REJECT are never active together: the newer result ends the other's pulse.
        const int other = OtherResultLine(i);
        if (other >= 0 && timers[other].Update(now)) {
          timers[other].Cancel();
          ++merged;
        }
        if (merged > 0) cut_pulses.fetch_add(merged, std::memory_order_relaxed);
      }
    }
    bool levels[kOutputs] = {};
    for (const int i : kReadOrder) {
      if (!outputs[i]) continue;
      timers[i].Update(now);
      deadline = std::min(deadline, timers[i].deadline_ns());
      levels[i] = wanted[i] || timers[i].active();
    }
    // A result line that ends goes first, so that PASS and REJECT are not active together
    // even between two writes; then every other change in the order above.
    for (int round = 0; round < 2; ++round) {
      for (int k = kOutputs - 1; k >= 0; --k) {
        const int i = kReadOrder[k];
        if (!outputs[i]) continue;
        const bool level = levels[i];
        if (level == applied[i]) continue;
        if (round == 0 && (level || OtherResultLine(i) < 0)) continue;
        if (gpiod_line_set_value(outputs[i], level ? 1 : 0) < 0) {
          RecordError(errno);  // retried at the next wake-up
          continue;
        }
        applied[i] = level;
      }
    }

    const std::int64_t wait_ns = std::max<std::int64_t>(0, deadline - now);
    const timespec timeout = {static_cast<time_t>(wait_ns / 1'000'000'000),
                              static_cast<long>(wait_ns % 1'000'000'000)};
    const int n = ppoll(fds, 2, &timeout, nullptr);
    if (n < 0) {
      if (errno != EINTR) RecordError(errno);
      continue;
    }
    if (fds[0].revents & POLLIN) {
      std::uint64_t count = 0;
      const ssize_t r = read(fds[0].fd, &count, sizeof count);
      (void)r;
    }
    if (!trigger) continue;
    if (fds[1].revents & (POLLERR | POLLHUP | POLLNVAL)) {
      RecordError(ENODEV);  // the chip went away: stop watching the trigger
      fds[1].fd = -1;
    } else if (fds[1].revents & POLLIN) {
      const int k = gpiod_line_event_read_multiple(trigger, events, kEventBatch);
      if (k < 0) RecordError(errno);
      const std::int64_t read_ns = SteadyNowNs();
      for (int e = 0; e < k; ++e) {
        const bool level = events[e].event_type == GPIOD_LINE_EVENT_RISING_EDGE;
        CountTrigger(debouncer, debouncer.Update(EventTimeNs(events[e], read_ns), level));
      }
    }
    // The end of the debounce window: does the line still have the new level?
    now = SteadyNowNs();
    if (debouncer.pending() && now >= debouncer.deadline_ns() && fds[1].fd >= 0) {
      const int value = gpiod_line_get_value(trigger);
      if (value < 0) {
        RecordError(errno);
        fds[1].fd = -1;  // the line cannot be read: stop watching it, as for a vanished chip
      } else {
        CountTrigger(debouncer, debouncer.Update(now, value != 0));
      }
    }
  }
}

Gpio::Gpio(const GpioOptions& options, CellState& state)
    : impl_(std::make_unique<Impl>(options, state)) {}

Gpio::~Gpio() {
  Stop();
}

int Gpio::Start() {
  return impl_->Start();
}

void Gpio::Stop() {
  impl_->Stop();
}

void Gpio::Set(GpioOutput output, bool active) {
  const int i = static_cast<int>(output);
  if (!impl_->gpiod || i < 0 || i >= kOutputs) return;
  if (impl_->requested[i].exchange(active, std::memory_order_acq_rel) != active) impl_->Wake();
}

void Gpio::Pulse(GpioOutput output) {
  const int i = static_cast<int>(output);
  if (!impl_->gpiod || i < 0 || i >= kOutputs) return;
  impl_->pulses[i].fetch_add(1, std::memory_order_acq_rel);
  impl_->Wake();
}

const char* Gpio::reason() const {
  return impl_->reason.c_str();
}

std::uint64_t Gpio::triggers() const {
  return impl_->triggers.load(std::memory_order_relaxed);
}

std::uint64_t Gpio::bounces() const {
  return impl_->bounces.load(std::memory_order_relaxed);
}

std::uint64_t Gpio::cut_pulses() const {
  return impl_->cut_pulses.load(std::memory_order_relaxed);
}

int Gpio::error() const {
  return impl_->error.load(std::memory_order_relaxed);
}

}  // namespace tribors::io
