// Set()/Pulse() run in the loop and must not allocate; neither may the timing logic.
#include <gtest/gtest.h>

#include "drivers/io/gpio.hpp"
#include "drivers/io/gpio_timing.hpp"
#include "tests/support/alloc_counter.hpp"

namespace tribors::io {
namespace {

TEST(GpioAlloc, SetAndPulseDoNotAllocate) {
  CellState state;
  GpioOptions none;
  GpioOptions gpiod;  // never started: Set/Pulse only post to the atomics
  gpiod.backend = "gpiod";
  Gpio a(none, state);
  Gpio b(gpiod, state);
  ASSERT_EQ(a.Start(), 0);
  test::StartCountingAllocations();
  for (int k = 0; k < 1000; ++k) {
    for (int i = 0; i < static_cast<int>(GpioOutput::kCount); ++i) {
      a.Set(static_cast<GpioOutput>(i), k & 1);
      b.Set(static_cast<GpioOutput>(i), k & 1);
      a.Pulse(static_cast<GpioOutput>(i));
      b.Pulse(static_cast<GpioOutput>(i));
    }
  }
  const test::AllocStats stats = test::StopCountingAllocations();
  EXPECT_EQ(stats.allocations, 0U);
}

TEST(GpioAlloc, TimingLogicDoesNotAllocate) {
  test::StartCountingAllocations();
  Debouncer d(1'000'000, GpioEdge::kBoth, true, false);
  PulseTimer p(20'000'000);
  for (std::int64_t t = 0; t < 100'000'000; t += 300'000) {
    d.Update(t, (t / 1'500'000) & 1);
    if (!p.Update(t)) p.Start(t);
  }
  const test::AllocStats stats = test::StopCountingAllocations();
  EXPECT_EQ(stats.allocations, 0U);
  EXPECT_GT(d.accepted(), 0U);
}

}  // namespace
}  // namespace tribors::io
