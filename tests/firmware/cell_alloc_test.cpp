// The cell loop allocates nothing per cycle after warm-up, in any thread: 250 cycles on a looping
// replay of real cube frames with the Modbus server running, a PLC polling it meanwhile and a
// feature log written for every match (the counter is process-wide, so it covers the loop, the
// server thread and the client).
#include <gtest/gtest.h>
#include <modbus.h>

#include <atomic>
#include <thread>

#include "drivers/io/modbus_server.hpp"
#include "firmware/cell.hpp"
#include "tests/support/alloc_counter.hpp"
#include "tests/support/cell_fixture.hpp"

namespace tribors::cell {
namespace {

TEST(CellAlloc, CyclesAllocateNothingAfterWarmUp) {
  const std::string rec = test::CubeRecording(0, 40);
  ASSERT_FALSE(rec.empty());
  // No time budget: the full search every frame, the worst case.
  CellConfig c = test::CubeCellConfig("alloc.toml", "replay:" + rec + "?pace=fast&loop=1");
  c.trigger = TriggerSource::kFreeRun;
  c.overwrite_unacknowledged = true;
  c.modbus_enabled = true;
  c.log_results = true;  // result lines are part of the cycle
  c.record_features = test::TempDir() + "/alloc_features.trfl";  // and a log record per match
  Cell cell(c);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;

  // A PLC polling status and writing the control register as fast as it can.
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", cell.modbus_port());
  ASSERT_NE(ctx, nullptr);
  // 2 s, not libmodbus' 0.5 s: one late reply (ThreadSanitizer stalls every thread now and then)
  // would leave this client reading each reply to the request before it, failing ever after.
  modbus_set_response_timeout(ctx, 2, 0);
  ASSERT_EQ(modbus_connect(ctx), 0);
  std::atomic<bool> stop{false};
  std::atomic<long> polls{0}, failures{0};
  std::thread plc([&] {
    std::uint16_t regs[64];
    while (!stop) {
      if (modbus_read_input_registers(ctx, 0, 46, regs) != 46) ++failures;
      if (modbus_read_registers(ctx, io::reg::kHoldingMirrorBase, 46, regs) != 46) ++failures;
      if (modbus_write_register(ctx, io::reg::kControl, io::reg::kCtlTriggerEnable) != 1)
        ++failures;
      ++polls;
    }
  });

  for (int i = 0; i < 50; ++i)
    cell.Step();  // warm-up: one full loop of the recording and more
  const std::uint64_t cycles0 = cell.counters().cycles;
  const long polls0 = polls.load();
  test::StartCountingAllocations();
  for (int i = 0; i < 250; ++i)
    cell.Step();
  const test::AllocStats stats = test::StopCountingAllocations();
  stop = true;
  plc.join();
  modbus_close(ctx);
  modbus_free(ctx);

  EXPECT_EQ(stats.allocations, 0u) << stats.bytes << " bytes";
  EXPECT_EQ(cell.counters().cycles - cycles0, 250u);
  EXPECT_GT(cell.counters().matches, 100u);  // frames were really recognized
  EXPECT_GT(polls.load() - polls0, 100);     // and the PLC was served meanwhile
  EXPECT_EQ(failures.load(), 0);
}

}  // namespace
}  // namespace tribors::cell
