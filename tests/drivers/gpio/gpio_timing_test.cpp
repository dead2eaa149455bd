// Debouncer and PulseTimer: the driver's timing logic, fed with (time, level) samples.
#include "drivers/io/gpio_timing.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>

namespace tribors::io {
namespace {

constexpr std::int64_t kUs = 1000;
constexpr std::int64_t kMs = 1000 * kUs;
constexpr std::int64_t kDebounce = 1 * kMs;
using Edge = Debouncer::Edge;

TEST(Debouncer, CleanEdgeIsAcceptedWhenTheWindowEnds) {
  Debouncer d(kDebounce, GpioEdge::kRising, /*active_low=*/false, /*initial_raw=*/false);
  EXPECT_EQ(d.deadline_ns(), kNoDeadlineNs);
  EXPECT_EQ(d.Update(10 * kMs, true), Edge::kNone);
  EXPECT_TRUE(d.pending());
  EXPECT_EQ(d.deadline_ns(), 10 * kMs + kDebounce);
  EXPECT_EQ(d.Update(10 * kMs + kDebounce - 1, true), Edge::kNone);  // re-read too early
  EXPECT_FALSE(d.level());
  EXPECT_EQ(d.Update(10 * kMs + kDebounce, true), Edge::kRising);
  EXPECT_FALSE(d.pending());
  EXPECT_TRUE(d.level());
  EXPECT_EQ(d.triggers(), 1U);
  EXPECT_EQ(d.accepted(), 1U);
  EXPECT_EQ(d.bounces(), 0U);
}

TEST(Debouncer, BouncesInsideTheWindowAreDiscardedAndCounted) {
  Debouncer d(kDebounce, GpioEdge::kRising, false, false);
  // A contact that chatters for 400 us before it stays closed: 5 changes, 1 edge.
  bool level = false;
  for (int i = 0; i < 5; ++i) {
    level = !level;
    EXPECT_EQ(d.Update(i * 100 * kUs, level), Edge::kNone) << i;
  }
  EXPECT_TRUE(level);
  EXPECT_EQ(d.deadline_ns(), 400 * kUs + kDebounce);  // each change restarts the window
  EXPECT_EQ(d.Update(400 * kUs + kDebounce - 1, true), Edge::kNone);
  EXPECT_EQ(d.Update(400 * kUs + kDebounce, true), Edge::kRising);
  EXPECT_EQ(d.triggers(), 1U);
  EXPECT_EQ(d.bounces(), 4U);
}

TEST(Debouncer, PulseShorterThanTheWindowIsIgnored) {
  Debouncer d(kDebounce, GpioEdge::kRising, false, false);
  EXPECT_EQ(d.Update(0, true), Edge::kNone);
  EXPECT_EQ(d.Update(500 * kUs, false), Edge::kNone);  // 500 us glitch
  EXPECT_EQ(d.Update(500 * kUs + kDebounce, false), Edge::kNone);
  EXPECT_FALSE(d.pending());
  EXPECT_FALSE(d.level());
  EXPECT_EQ(d.triggers(), 0U);
  EXPECT_EQ(d.accepted(), 0U);
  EXPECT_EQ(d.bounces(), 2U);  // both changes of the glitch
}

TEST(Debouncer, FallingEdgeTriggersAndTheRisingReturnDoesNot) {
  Debouncer d(kDebounce, GpioEdge::kFalling, false, /*initial_raw=*/true);
  EXPECT_TRUE(d.level());
  d.Update(0, false);
  EXPECT_EQ(d.Update(kDebounce, false), Edge::kFalling);
  EXPECT_EQ(d.triggers(), 1U);
  d.Update(5 * kMs, true);
  EXPECT_EQ(d.Update(5 * kMs + kDebounce, true), Edge::kRising);  // accepted, not a trigger
  EXPECT_EQ(d.triggers(), 1U);
  EXPECT_EQ(d.accepted(), 2U);
}

TEST(Debouncer, BothEdgesTrigger) {
  Debouncer d(kDebounce, GpioEdge::kBoth, false, false);
  d.Update(0, true);
  EXPECT_EQ(d.Update(kDebounce, true), Edge::kRising);
  d.Update(5 * kMs, false);
  EXPECT_EQ(d.Update(5 * kMs + kDebounce, false), Edge::kFalling);
  EXPECT_EQ(d.triggers(), 2U);
}

TEST(Debouncer, ActiveLowInvertsThePhysicalLevel) {
  // Inactive = physical high; pulling the line low is the (logical) rising edge.
  Debouncer d(kDebounce, GpioEdge::kRising, /*active_low=*/true, /*initial_raw=*/true);
  EXPECT_FALSE(d.level());
  d.Update(0, false);
  EXPECT_EQ(d.Update(kDebounce, false), Edge::kRising);
  EXPECT_TRUE(d.level());
  EXPECT_EQ(d.triggers(), 1U);
  d.Update(3 * kMs, true);
  EXPECT_EQ(d.Update(3 * kMs + kDebounce, true), Edge::kFalling);
  EXPECT_EQ(d.triggers(), 1U);
}

TEST(Debouncer, ZeroDebounceAcceptsEveryChangeAtOnce) {
  Debouncer d(0, GpioEdge::kRising, false, false);
  EXPECT_EQ(d.Update(0, true), Edge::kRising);
  EXPECT_EQ(d.Update(1, false), Edge::kFalling);
  EXPECT_EQ(d.Update(2, true), Edge::kRising);
  EXPECT_FALSE(d.pending());
  EXPECT_EQ(d.triggers(), 2U);
  EXPECT_EQ(d.bounces(), 0U);
}

TEST(Debouncer, ChangeAfterAnUnreadWindowFirstSettlesThePendingEdge) {
  // The re-read at the deadline came late: the next event shows the level lasted the window.
  Debouncer d(kDebounce, GpioEdge::kRising, false, false);
  d.Update(0, true);
  EXPECT_EQ(d.Update(3 * kMs, false), Edge::kRising);
  EXPECT_TRUE(d.pending());  // the falling change now has its own window
  EXPECT_EQ(d.Update(4 * kMs, false), Edge::kFalling);
  EXPECT_EQ(d.triggers(), 1U);
  EXPECT_EQ(d.bounces(), 0U);
}

TEST(Debouncer, SampleWithTheKnownLevelIsNoChange) {
  Debouncer d(kDebounce, GpioEdge::kRising, false, false);
  EXPECT_EQ(d.Update(0, false), Edge::kNone);
  EXPECT_FALSE(d.pending());
  d.Update(kMs, true);
  d.Update(kMs + 10 * kUs, true);  // the same level again (an event read twice): no restart
  EXPECT_EQ(d.deadline_ns(), kMs + kDebounce);
}

TEST(Debouncer, EarlierTimestampIsClampedToTheLatest) {
  Debouncer d(kDebounce, GpioEdge::kRising, false, false);
  d.Update(10 * kMs, false);
  d.Update(5 * kMs, true);  // out of order: taken as 10 ms
  EXPECT_EQ(d.deadline_ns(), 10 * kMs + kDebounce);
}

TEST(Debouncer, SeededChatteringPressesCountOncePerPress) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> bounces(0, 6);
  std::uniform_int_distribution<std::int64_t> gap(5 * kUs, kDebounce - 1);
  std::uniform_int_distribution<std::int64_t> hold(kDebounce, 20 * kMs);
  Debouncer d(kDebounce, GpioEdge::kRising, false, false);
  std::int64_t t = 0;
  bool level = false;
  std::uint64_t changes = 0;
  auto change = [&](bool to) {
    level = to;
    ++changes;
    d.Update(t, level);
  };
  constexpr int kPresses = 200;
  for (int press = 0; press < kPresses; ++press) {
    for (bool target : {true, false}) {
      change(target);
      for (int b = bounces(rng); b > 0; --b) {  // even number of extra changes: ends at target
        t += gap(rng);
        change(!target);
        t += gap(rng);
        change(target);
      }
      t += hold(rng);
      d.Update(t, level);  // the driver's re-read at (or after) the deadline
    }
  }
  EXPECT_EQ(d.triggers(), static_cast<std::uint64_t>(kPresses));
  EXPECT_EQ(d.accepted(), 2U * kPresses);
  EXPECT_EQ(d.accepted() + d.bounces(), changes);
}

TEST(PulseTimer, IsActiveForItsWidth) {
  PulseTimer p(20 * kMs);
  EXPECT_FALSE(p.active());
  EXPECT_EQ(p.deadline_ns(), kNoDeadlineNs);
  p.Start(100 * kMs);
  EXPECT_TRUE(p.Update(100 * kMs));
  EXPECT_EQ(p.deadline_ns(), 120 * kMs);
  EXPECT_TRUE(p.Update(120 * kMs - 1));
  EXPECT_FALSE(p.Update(120 * kMs));
  EXPECT_EQ(p.deadline_ns(), kNoDeadlineNs);
}

TEST(PulseTimer, StartDuringAPulseRestartsTheWidth) {
  PulseTimer p(20 * kMs);
  p.Start(0);
  p.Start(15 * kMs);
  EXPECT_TRUE(p.Update(30 * kMs));
  EXPECT_EQ(p.deadline_ns(), 35 * kMs);
  EXPECT_FALSE(p.Update(35 * kMs));
}

TEST(PulseTimer, LateUpdateEndsThePulse) {
  PulseTimer p(kMs);
  p.Start(0);
  EXPECT_FALSE(p.Update(1000 * kMs));
  p.Start(2000 * kMs);
  p.Cancel();
  EXPECT_FALSE(p.active());
}

}  // namespace
}  // namespace tribors::io
