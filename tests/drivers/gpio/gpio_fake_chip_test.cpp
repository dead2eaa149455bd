// The gpiod backend of Gpio (its thread: edge events, debounce re-reads, pulse ends, wake-ups
// from Set/Pulse, error paths) against a fake chip (tests/support/fake_gpiod.hpp: this container
// has no gpio-sim/gpio-mockup); gpio_sim_test runs the same driver against a kernel device where
// one exists.
#include <fcntl.h>
#include <gpiod.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "drivers/io/gpio.hpp"
#include "tests/support/fake_gpiod.hpp"

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;
using namespace tribors::test::fake_gpiod;

namespace tribors::io {
namespace {

constexpr unsigned kTrigger = 0, kReady = 1, kReject = 2, kFault = 3, kPass = 5;

class FakeChip : public ::testing::Test {
 protected:
  void SetUp() override { ResetFake(); }
  void TearDown() override { ResetFake(); }
  static GpioOptions Options() {
    GpioOptions o;
    o.backend = "gpiod";
    o.chip = "gpiochip0";
    o.trigger.offset = kTrigger;
    o.debounce_us = 5000;
    o.outputs[static_cast<int>(GpioOutput::kReady)].offset = kReady;
    o.outputs[static_cast<int>(GpioOutput::kReject)].offset = kReject;
    o.outputs[static_cast<int>(GpioOutput::kReject)].active_low = true;
    o.outputs[static_cast<int>(GpioOutput::kPass)].name = "PASS_OUT";
    o.pulse_ms = 30;
    return o;
  }
};

TEST_F(FakeChip, RequestsOutputsInactiveRespectingActiveLow) {
  CellState state;
  Gpio gpio(Options(), state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  {
    std::lock_guard lock(g_mutex);
    EXPECT_TRUE(g_chip.lines[kReady].requested && g_chip.lines[kReady].output);
    EXPECT_EQ(g_chip.lines[kReady].flags, 0);
    EXPECT_EQ(g_chip.lines[kReject].flags, GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW);
    EXPECT_TRUE(g_chip.lines[kPass].requested);  // found by name
    EXPECT_TRUE(g_chip.lines[kTrigger].events);
    EXPECT_EQ(g_chip.lines[kTrigger].flags, 0);  // the debouncer applies active_low
    for (unsigned i : {kReady, kReject, kPass})
      EXPECT_EQ(g_chip.lines[i].value, 0) << i;
  }
  gpio.Stop();
  std::lock_guard lock(g_mutex);
  EXPECT_FALSE(g_open);
  for (const auto& l : g_chip.lines)
    EXPECT_FALSE(l.requested) << l.offset;
}

TEST_F(FakeChip, CleanEdgeIsOneTrigger) {
  CellState state;
  Gpio gpio(Options(), state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  const auto t0 = Clock::now();
  Drive(kTrigger, true);
  ASSERT_TRUE(Eventually([&] { return gpio.triggers() == 1; }));
  const auto latency = Clock::now() - t0;
  EXPECT_GE(latency, 5ms);  // not before the debounce window ended
  std::printf("trigger accepted after %.2f ms (debounce 5 ms)\n",
              std::chrono::duration<double, std::milli>(latency).count());
  EXPECT_EQ(state.control.gpio_triggers.load(), 1U);
  Drive(kTrigger, false);
  std::this_thread::sleep_for(20ms);
  EXPECT_EQ(gpio.triggers(), 1U);  // falling edge: accepted, not a trigger
  EXPECT_EQ(gpio.bounces(), 0U);
  EXPECT_EQ(gpio.error(), 0);
}

TEST_F(FakeChip, ChatterIsOneTriggerAndGlitchesNone) {
  CellState state;
  GpioOptions o = Options();
  o.debounce_us = 20'000;  // wide, so that a loaded machine's late wake-ups stay inside it
  Gpio gpio(o, state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  for (bool level : {true, false, true, false, true}) {  // 5 changes within ~1 ms
    Drive(kTrigger, level);
    std::this_thread::sleep_for(100us);
  }
  ASSERT_TRUE(Eventually([&] { return gpio.triggers() == 1; }));
  EXPECT_EQ(gpio.bounces(), 4U);
  Drive(kTrigger, false);
  std::this_thread::sleep_for(50ms);
  const std::uint64_t bounces = gpio.bounces();
  Drive(kTrigger, true);  // a 1 ms glitch
  std::this_thread::sleep_for(1ms);
  Drive(kTrigger, false);
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(gpio.triggers(), 1U);
  EXPECT_EQ(gpio.bounces(), bounces + 2);
  EXPECT_EQ(state.control.gpio_triggers.load(), 1U);
}

TEST_F(FakeChip, ActiveLowFallingInputIsARisingTrigger) {
  ResetFake();
  {
    std::lock_guard lock(g_mutex);
    g_chip.lines[kTrigger].raw_in = 1;  // idle high
  }
  CellState state;
  GpioOptions o = Options();
  o.trigger.active_low = true;
  Gpio gpio(o, state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  Drive(kTrigger, false);
  ASSERT_TRUE(Eventually([&] { return gpio.triggers() == 1; }));
  Drive(kTrigger, true);
  std::this_thread::sleep_for(20ms);
  EXPECT_EQ(gpio.triggers(), 1U);
}

TEST_F(FakeChip, SetWakesTheThreadAndPulsesEndOnTime) {
  CellState state;
  Gpio gpio(Options(), state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  std::this_thread::sleep_for(5ms);  // the thread sleeps in its 50 ms wait
  const auto t0 = Clock::now();
  gpio.Set(GpioOutput::kReady, true);
  ASSERT_TRUE(Eventually([] { return OutputValue(kReady) == 1; }));
  const auto set_latency = Clock::now() - t0;
  std::printf("Set() applied after %.3f ms\n",
              std::chrono::duration<double, std::milli>(set_latency).count());
  EXPECT_LT(set_latency, 40ms);  // woken, not the 50 ms timeout

  gpio.Pulse(GpioOutput::kPass);
  ASSERT_TRUE(Eventually([] { return Writes(kPass).size() >= 3; }));  // request, on, off
  const auto w = Writes(kPass);
  ASSERT_EQ(w.size(), 3U);
  EXPECT_EQ(w[1].value, 1);
  EXPECT_EQ(w[2].value, 0);
  const double width_ms = std::chrono::duration<double, std::milli>(w[2].at - w[1].at).count();
  std::printf("PASS pulse %.2f ms (pulse_ms 30)\n", width_ms);
  EXPECT_GE(width_ms, 30.0);
  // It ends: a generous bound, the machine may be loaded (the wake-up itself is checked above).
  EXPECT_LT(width_ms, 150.0);

  // A level set during a pulse keeps the line active after the pulse.
  gpio.Set(GpioOutput::kReject, true);
  gpio.Pulse(GpioOutput::kReject);
  std::this_thread::sleep_for(60ms);
  EXPECT_EQ(OutputValue(kReject), 1);
  gpio.Set(GpioOutput::kReject, false);
  ASSERT_TRUE(Eventually([] { return OutputValue(kReject) == 0; }));

  gpio.Set(GpioOutput::kBusy, true);  // not connected: nothing happens
  gpio.Stop();
  EXPECT_EQ(OutputValue(kReady), 0);  // Stop drives the outputs inactive
}

TEST_F(FakeChip, LineErrorsNameTheLine) {
  CellState state;
  {
    GpioOptions o = Options();
    o.outputs[static_cast<int>(GpioOutput::kFault)].name = "FAULT_OUT";
    Gpio gpio(o, state);
    EXPECT_EQ(gpio.Start(), -ENOENT);
    EXPECT_STREQ(gpio.reason(), "gpio.fault: line \"FAULT_OUT\" not found on gpiochip0");
  }
  {
    GpioOptions o = Options();
    o.outputs[static_cast<int>(GpioOutput::kFault)].offset = 8;
    Gpio gpio(o, state);
    EXPECT_EQ(gpio.Start(), -ENOENT);
    EXPECT_STREQ(gpio.reason(), "gpio.fault: line 8 not found on gpiochip0 (it has 8 lines)");
  }
  {
    GpioOptions o = Options();
    o.outputs[static_cast<int>(GpioOutput::kFault)].offset = kPass;  // PASS by name = 5
    Gpio gpio(o, state);
    EXPECT_EQ(gpio.Start(), -EBUSY);
    EXPECT_STREQ(gpio.reason(), "gpio.fault: line 5 on gpiochip0 is the same line as gpio.pass");
  }
  {
    {
      std::lock_guard lock(g_mutex);
      g_chip.lines[7].name = "PASS_OUT";  // a second line of that name
    }
    Gpio gpio(Options(), state);
    EXPECT_EQ(gpio.Start(), -EINVAL);
    EXPECT_STREQ(gpio.reason(),
                 "gpio.pass: line \"PASS_OUT\" is not unique on gpiochip0 (lines 5 and 7 have "
                 "that name; give the offset instead)");
    std::lock_guard lock(g_mutex);
    g_chip.lines[7].name.clear();
    for (const auto& l : g_chip.lines)
      EXPECT_FALSE(l.requested) << l.offset;
  }
  {
    {
      std::lock_guard lock(g_mutex);
      g_chip.lines[kReady].request_errno = EBUSY;  // used by another process
    }
    Gpio gpio(Options(), state);
    EXPECT_EQ(gpio.Start(), -EBUSY);
    EXPECT_STREQ(gpio.reason(),
                 "gpio.ready: line 1 on gpiochip0: request as output failed: Device or "
                 "resource busy");
    std::lock_guard lock(g_mutex);
    for (const auto& l : g_chip.lines)
      EXPECT_FALSE(l.requested) << l.offset;  // cleaned up
    EXPECT_FALSE(g_open);
  }
}

TEST_F(FakeChip, VanishingTriggerIsReportedNotSpun) {
  CellState state;
  Gpio gpio(Options(), state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  {
    std::lock_guard lock(g_mutex);
    close(g_chip.lines[kTrigger].pipe_fds[1]);  // POLLHUP on the event fd
    g_chip.lines[kTrigger].pipe_fds[1] = -1;
  }
  EXPECT_TRUE(Eventually([&] { return gpio.error() == -ENODEV; }));
  gpio.Pulse(GpioOutput::kPass);  // outputs keep working
  EXPECT_TRUE(Eventually([] { return Writes(kPass).size() >= 3; }));
}

// A stopping cell is not working: FAULT is driven active at Stop (a PLC wired fail-safe, FAULT
// active low, reads a fault), the other outputs inactive.
TEST_F(FakeChip, StopDrivesFaultActiveAndTheOthersInactive) {
  CellState state;
  GpioOptions o = Options();
  o.outputs[static_cast<int>(GpioOutput::kFault)].offset = kFault;
  o.outputs[static_cast<int>(GpioOutput::kFault)].active_low = true;
  Gpio gpio(o, state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  EXPECT_EQ(OutputValue(kFault), 0);  // running, no fault
  gpio.Set(GpioOutput::kReady, true);
  ASSERT_TRUE(Eventually([] { return OutputValue(kReady) == 1; }));
  gpio.Stop();
  EXPECT_EQ(OutputValue(kFault), 1);  // logical 1: active (physically low with active_low)
  EXPECT_EQ(OutputValue(kReady), 0);
  EXPECT_EQ(OutputValue(kReject), 0);
}

// A result's lines change before READY does: PASS asked for just before READY is written
// before it, whichever of the two the thread's wake-up finds (it wrote the lines in index order,
// READY first, when one wake-up saw both). The first round comes right after Start(): a pulse
// asked for before the thread ran was lost.
TEST_F(FakeChip, ResultLinesAreWrittenBeforeReady) {
  CellState state;
  Gpio gpio(Options(), state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  for (int round = 0; round < 5; ++round) {
    {
      std::lock_guard lock(g_mutex);
      g_writes.clear();
    }
    gpio.Pulse(GpioOutput::kPass);  // in the cell's order: the result, then READY
    gpio.Set(GpioOutput::kReady, true);
    ASSERT_TRUE(Eventually([] { return OutputValue(kReady) == 1 && OutputValue(kPass) == 1; }));
    std::vector<unsigned> order;
    {
      std::lock_guard lock(g_mutex);
      for (const auto& w : g_writes)
        if (w.value == 1) order.push_back(w.offset);
    }
    ASSERT_EQ(order.size(), 2U);
    EXPECT_EQ(order[0], kPass) << "round " << round;
    EXPECT_EQ(order[1], kReady) << "round " << round;
    gpio.Set(GpioOutput::kReady, false);
    ASSERT_TRUE(Eventually([] { return OutputValue(kReady) == 0 && OutputValue(kPass) == 0; }));
  }
}

// The trigger's chip goes away in the middle of a debounce window: the thread stops watching
// it and sleeps; it used to spin in ppoll() with a deadline in the past (a whole core).
TEST_F(FakeChip, TriggerLostMidDebounceDoesNotSpin) {
  CellState state;
  GpioOptions o = Options();
  o.debounce_us = 200'000;  // the window is still open when the chip goes
  Gpio gpio(o, state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  Drive(kTrigger, true);
  std::this_thread::sleep_for(20ms);  // the edge is read: a change pending
  {
    std::lock_guard lock(g_mutex);
    close(g_chip.lines[kTrigger].pipe_fds[1]);  // POLLHUP on the event fd
    g_chip.lines[kTrigger].pipe_fds[1] = -1;
  }
  ASSERT_TRUE(Eventually([&] { return gpio.error() == -ENODEV; }));
  std::this_thread::sleep_for(300ms);  // past the window's end
  timespec a{}, b{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &a);
  std::this_thread::sleep_for(300ms);
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &b);
  const double cpu_ms = (b.tv_sec - a.tv_sec) * 1e3 + (b.tv_nsec - a.tv_nsec) * 1e-6;
  std::printf("process CPU over 300 ms with the trigger gone: %.1f ms\n", cpu_ms);
  EXPECT_LT(cpu_ms, 100.0);  // spinning takes the whole 300 ms
  EXPECT_EQ(gpio.triggers(), 0U);
}

// Results faster than pulse_ms: a REJECT asked for during a PASS pulse ends the PASS pulse (the
// two lines were both active, an answer no PLC can read), and a second REJECT during the REJECT
// pulse restarts it. Both count in cut_pulses(), which the cell logs.
TEST_F(FakeChip, PassAndRejectPulsesAreNeverActiveTogether) {
  CellState state;
  GpioOptions o = Options();
  o.pulse_ms = 200;
  Gpio gpio(o, state);
  ASSERT_EQ(gpio.Start(), 0) << gpio.reason();
  gpio.Pulse(GpioOutput::kPass);
  ASSERT_TRUE(Eventually([] { return OutputValue(kPass) == 1; }));
  EXPECT_EQ(gpio.cut_pulses(), 0U);
  gpio.Pulse(GpioOutput::kReject);
  ASSERT_TRUE(Eventually([] { return OutputValue(kReject) == 1; }));
  EXPECT_EQ(OutputValue(kPass), 0);
  EXPECT_EQ(gpio.cut_pulses(), 1U);
  std::this_thread::sleep_for(100ms);
  gpio.Pulse(GpioOutput::kReject);  // merges with the running pulse
  ASSERT_TRUE(Eventually([&] { return gpio.cut_pulses() == 2U; }));
  const auto restarted = Clock::now();
  ASSERT_TRUE(Eventually([] { return OutputValue(kReject) == 0; }, 2s));
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - restarted).count();
  std::printf("REJECT ended %.1f ms after the restart (pulse_ms 200)\n", ms);
  EXPECT_GE(ms, 150.0);  // the restart, not the first pulse's end 100 ms in
  gpio.Stop();

  // Replayed in write order, the two result lines are never active at once.
  std::vector<OutputWrite> writes;
  {
    std::lock_guard lock(g_mutex);
    writes = g_writes;
  }
  int pass = 0, reject = 0, both = 0, rejects_on = 0;
  for (const OutputWrite& w : writes) {
    if (w.offset == kPass) pass = w.value;
    if (w.offset == kReject) {
      rejects_on += w.value == 1 && reject == 0;
      reject = w.value;
    }
    both += pass == 1 && reject == 1;
  }
  EXPECT_EQ(both, 0);
  EXPECT_EQ(rejects_on, 1);  // one REJECT pulse, restarted, not two
}

}  // namespace
}  // namespace tribors::io
