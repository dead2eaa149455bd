// The short soak (tests/support/cell_soak.hpp; the 200,000-cycle run is tests/bench/
// cell_soak_bench): 5,000 (under a sanitizer 500) Modbus trigger handshakes on a fast looping
// replay while two more clients poll the status at 1 kHz. Asserts the benchmark's criteria: RSS
// flat after warm-up (within 1 MiB), no heap allocation in any thread during the measured cycles,
// every Modbus request answered, exactly one result per trigger and no fault, and no latency drift
// between the first and the last 500 cycles (generous: end <= 3 x start + 5 ms, the machine is
// shared).
#include <gtest/gtest.h>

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

}  // namespace
}  // namespace tribors::test
