#pragma once
/// A fake libgpiod 1.6 chip "gpiochip0" of 8 lines for tests of the gpiod backend of Gpio, where
/// no gpio-sim/gpio-mockup exists. The header defines the libgpiod functions the driver calls
/// (drivers/io/gpio.cpp): definitions in the executable take precedence over libgpiod.so's (ELF
/// symbol interposition), and struct gpiod_chip/gpiod_line are opaque in <gpiod.h>, so the fake
/// defines them. Include it in ONE source file of a test binary: only that binary sees the fake.
/// Lines 5 and 6 are named PASS_OUT and TRIG_IN; every other line is unnamed.
#include <fcntl.h>
#include <gpiod.h>
#include <gtest/gtest.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace tribors::test::fake_gpiod {

using Clock = std::chrono::steady_clock;

constexpr unsigned kFakeLines = 8;

struct OutputWrite {
  unsigned offset;
  int value;  ///< as set by the consumer (logical)
  Clock::time_point at;
};

}  // namespace tribors::test::fake_gpiod

struct gpiod_line {
  unsigned offset = 0;
  std::string name;
  bool requested = false;
  bool output = false;
  bool events = false;
  int flags = 0;
  int value = 0;   ///< output: logical value set by the consumer
  int raw_in = 0;  ///< input: physical level
  int request_errno = 0;
  int set_errno = 0;           ///< gpiod_line_set_value fails with this errno (0: succeeds)
  int pipe_fds[2] = {-1, -1};  ///< one byte per queued event
  std::deque<gpiod_line_event> queue;
};

struct gpiod_chip {
  gpiod_line lines[tribors::test::fake_gpiod::kFakeLines];
};

namespace tribors::test::fake_gpiod {

inline std::mutex g_mutex;
inline gpiod_chip g_chip;
inline bool g_open = false;
inline std::vector<OutputWrite> g_writes;

inline void ResetFake() {
  std::lock_guard lock(g_mutex);
  for (unsigned i = 0; i < kFakeLines; ++i) {
    gpiod_line& l = g_chip.lines[i];
    if (l.pipe_fds[0] >= 0) close(l.pipe_fds[0]);
    if (l.pipe_fds[1] >= 0) close(l.pipe_fds[1]);
    l = gpiod_line{};
    l.offset = i;
  }
  g_chip.lines[5].name = "PASS_OUT";
  g_chip.lines[6].name = "TRIG_IN";
  g_open = false;
  g_writes.clear();
}

/// Changes the physical level of input `offset` and queues the edge event, like the kernel.
inline void Drive(unsigned offset, bool level) {
  std::lock_guard lock(g_mutex);
  gpiod_line& l = g_chip.lines[offset];
  if (l.raw_in == static_cast<int>(level)) return;
  l.raw_in = level;
  if (!l.events) return;
  gpiod_line_event e{};
  clock_gettime(CLOCK_MONOTONIC, &e.ts);
  e.event_type = level ? GPIOD_LINE_EVENT_RISING_EDGE : GPIOD_LINE_EVENT_FALLING_EDGE;
  l.queue.push_back(e);
  const char byte = 1;
  EXPECT_EQ(write(l.pipe_fds[1], &byte, 1), 1);
}

inline std::vector<OutputWrite> Writes(unsigned offset) {
  std::lock_guard lock(g_mutex);
  std::vector<OutputWrite> out;
  for (const auto& w : g_writes)
    if (w.offset == offset) out.push_back(w);
  return out;
}

inline int OutputValue(unsigned offset) {
  std::lock_guard lock(g_mutex);
  return g_chip.lines[offset].value;
}

template <typename F>
bool Eventually(F done, std::chrono::milliseconds limit = std::chrono::milliseconds(1000)) {
  const auto end = Clock::now() + limit;
  while (Clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return done();
}

inline int Request(gpiod_line* line, int flags, bool output, int value) {
  std::lock_guard lock(g_mutex);
  if (line->request_errno) {
    errno = line->request_errno;
    return -1;
  }
  if (line->requested) {
    errno = EBUSY;
    return -1;
  }
  line->requested = true;
  line->output = output;
  line->flags = flags;
  line->value = value;
  if (output) g_writes.push_back({line->offset, value, Clock::now()});
  return 0;
}

}  // namespace tribors::test::fake_gpiod

// ---- the fake libgpiod 1.6 (only what drivers/io/gpio.cpp calls) ----
namespace fg = tribors::test::fake_gpiod;
extern "C" {

gpiod_chip* gpiod_chip_open_lookup(const char* descr) {
  const std::string d = descr;
  if (d != "gpiochip0" && d != "/dev/gpiochip0" && d != "0") {
    errno = ENOENT;
    return nullptr;
  }
  std::lock_guard lock(fg::g_mutex);
  fg::g_open = true;
  return &fg::g_chip;
}
void gpiod_chip_close(gpiod_chip* chip) {
  std::lock_guard lock(fg::g_mutex);
  EXPECT_EQ(chip, &fg::g_chip);
  fg::g_open = false;
}
const char* gpiod_chip_name(gpiod_chip*) {
  return "gpiochip0";
}
unsigned int gpiod_chip_num_lines(gpiod_chip*) {
  return fg::kFakeLines;
}
gpiod_line* gpiod_chip_get_line(gpiod_chip* chip, unsigned int offset) {
  if (offset >= fg::kFakeLines) {
    errno = EINVAL;
    return nullptr;
  }
  return &chip->lines[offset];
}
const char* gpiod_line_name(gpiod_line* line) {
  return line->name.empty() ? nullptr : line->name.c_str();  // libgpiod: NULL when unnamed
}
int gpiod_line_request_output_flags(gpiod_line* line, const char*, int flags, int value) {
  return fg::Request(line, flags, true, value);
}
int gpiod_line_request_both_edges_events_flags(gpiod_line* line, const char*, int flags) {
  const int rc = fg::Request(line, flags, false, 0);
  if (rc == 0) {
    std::lock_guard lock(fg::g_mutex);
    line->events = true;
    EXPECT_EQ(pipe2(line->pipe_fds, O_CLOEXEC | O_NONBLOCK), 0);
  }
  return rc;
}
void gpiod_line_release(gpiod_line* line) {
  std::lock_guard lock(fg::g_mutex);
  line->requested = false;
  line->events = false;
}
int gpiod_line_get_value(gpiod_line* line) {
  std::lock_guard lock(fg::g_mutex);
  return line->output ? line->value : line->raw_in;
}
int gpiod_line_set_value(gpiod_line* line, int value) {
  std::lock_guard lock(fg::g_mutex);
  if (line->set_errno) {
    errno = line->set_errno;
    return -1;
  }
  EXPECT_TRUE(line->requested && line->output) << "set_value on line " << line->offset;
  line->value = value;
  fg::g_writes.push_back({line->offset, value, fg::Clock::now()});
  return 0;
}
int gpiod_line_event_get_fd(gpiod_line* line) {
  std::lock_guard lock(fg::g_mutex);
  return line->events ? line->pipe_fds[0] : -1;
}
int gpiod_line_event_read_multiple(gpiod_line* line, gpiod_line_event* events,
                                   unsigned int num_events) {
  std::lock_guard lock(fg::g_mutex);
  unsigned n = 0;
  while (n < num_events && !line->queue.empty()) {
    events[n++] = line->queue.front();
    line->queue.pop_front();
    char byte;
    EXPECT_EQ(read(line->pipe_fds[0], &byte, 1), 1);
  }
  return static_cast<int>(n);
}

}  // extern "C"
