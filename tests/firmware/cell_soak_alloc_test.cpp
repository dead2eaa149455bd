// The short soak (tests/support/cell_soak.hpp; the 200,000-cycle run is tests/bench/
// cell_soak_bench): 5,000 (under a sanitizer 500) Modbus trigger handshakes on a fast looping
// replay while two more clients poll the status at 1 kHz. Asserts the benchmark's criteria: RSS
// flat after warm-up (within 1 MiB), no heap allocation in any thread during the measured cycles,
// every Modbus request answered, exactly one result per trigger and no fault, and no latency drift
// between the first and the last 500 cycles (generous: end <= 3 x start + 5 ms, the machine is
// shared).
#include <gtest/gtest.h>

#include <vector>

#include "tests/support/cell_soak.hpp"
#include "tests/support/sanitizers.hpp"

namespace tribors::test {
namespace {

TEST(CellSoak, FiveThousandHandshakesFlatMemoryNoAllocationEveryRequestAnswered) {
  ASSERT_TRUE(HaveVisp()) << "visp-images-data is not installed";
  SoakOptions o;
#if defined(TRIBORS_UNDER_SANITIZER)
  // Under a sanitizer a cycle is 5-10x slower and the races or memory errors are what matters:
  // 500 cycles (clang ASan: ~75 s).
  o.cycles = 500;
  o.warmup_cycles = 100;
  o.window = 100;
#if defined(TRIBORS_UNDER_ASAN)
  // ASan makes recognition ~5x slower: the production budget of 25 ms would end every real frame
  // in a timeout. 10x the budget keeps the match count meaningful.
  o.time_budget_ms = 250;
#endif
#else
  o.cycles = 5000;
  o.warmup_cycles = 500;
  o.window = 500;
#endif
  SoakReport r;
  {
    DiscardStdout quiet;  // the cell's result lines
    r = RunSoak(o);
  }
  PrintSoak(stdout, o, r);
  SoakCriteria k;
  k.latency_ratio = 3.0;
  k.latency_slack_ms = 5.0;
  for (const std::string& failure : SoakFailures(o, r, k))
    ADD_FAILURE() << failure;
  EXPECT_EQ(r.cycles, o.cycles);
  EXPECT_EQ(r.allocations, 0u);
  EXPECT_EQ(r.requests_answered, r.requests_sent);
  EXPECT_GT(r.poll_requests, 1000u);  // the pollers were really polling meanwhile
#if !defined(TRIBORS_UNDER_TSAN)      // (under TSan the 25 ms budget runs out on every real frame)
  EXPECT_GT(r.matches, static_cast<std::uint64_t>(o.cycles / 20));  // every 10th frame is real
#endif
}

// The drift criterion's tail: a window of 100 cycles (the sanitizer runs) is judged by its p90,
// so one stall (its p99 is its largest cycle) does not fail a run; a window of 500 by its p99.
TEST(CellSoak, LatencyTailIsP90InSmallWindowsAndP99InLargeOnes) {
  auto window = [](std::size_t n, float typical, float stall) {
    std::vector<float> v(n, typical);
    v.back() = stall;
    return soak::Percentiles(v);
  };
  SoakOptions o;
  o.cycles = 0;
  SoakCriteria k;
  k.latency_ratio = 3.0;
  k.latency_slack_ms = 5.0;
  SoakReport r;
  r.start = window(100, 16, 51);
  r.end = window(100, 16, 214);
  EXPECT_TRUE(SoakFailures(o, r, k).empty());
  r.end = window(100, 80, 80);  // the whole window slower
  ASSERT_EQ(SoakFailures(o, r, k).size(), 2u);
  EXPECT_EQ(SoakFailures(o, r, k)[1].rfind("latency p90 drifted", 0), 0u);
  r.start = window(500, 16, 51);
  std::vector<float> end(500, 16);
  for (std::size_t i = 490; i < 500; ++i)
    end[i] = 214;  // 10 stalls of 500: its p99
  r.end = soak::Percentiles(end);
  ASSERT_EQ(SoakFailures(o, r, k).size(), 1u);
  EXPECT_EQ(SoakFailures(o, r, k)[0].rfind("latency p99 drifted", 0), 0u);
}

}  // namespace
}  // namespace tribors::test
