// The server answers requests without touching the heap after Start(). The allocation counter is
// process-wide, so the client side (libmodbus calls with preallocated buffers) must allocate
// nothing either; the measurement covers both threads between two points after warm-up.
#include <gtest/gtest.h>

#include <cstdint>
#include <new>

#include "drivers/io/modbus_server.hpp"
#include "tests/drivers/modbus/modbus_test_support.hpp"
#include "tests/support/alloc_counter.hpp"

namespace tribors::io {
namespace {

constexpr int kRounds = 250;  ///< 4 requests each: 1000 requests measured

/// One round of what a PLC does: poll status, read the result, pulse the trigger, and a refused
/// write (exception path). Returns the number of calls that did not give the expected result.
int PlcRound(modbus_t* plc, std::uint16_t* registers, bool trigger) {
  int failures = 0;
  if (modbus_read_input_registers(plc, 0, reg::kInputCount, registers) != reg::kInputCount)
    ++failures;
  if (modbus_read_registers(plc, reg::kHoldingMirrorBase, 46, registers) != 46) ++failures;
  const std::uint16_t control = reg::kCtlTriggerEnable | (trigger ? reg::kCtlTrigger : 0);
  if (modbus_write_register(plc, reg::kControl, control) != 1) ++failures;
  if (modbus_write_register(plc, reg::kHoldingMirrorBase, 1) != -1) ++failures;
  return failures;
}

TEST(ModbusServerAlloc, AnsweringRequestsAllocatesNothing) {
  CellState state;
  CellStatus status;
  status.ready = true;
  status.online = true;
  state.status.Store(status);
  ModbusServer server(test::TestOptions(), state);
  ASSERT_EQ(server.Start(), 0) << server.reason();
  test::ModbusClient plc = test::Connect(server.port());
  ASSERT_TRUE(plc);
  std::uint16_t registers[reg::kInputCount] = {};
  int failures = 0;
  for (int i = 0; i < 20; ++i)
    failures += PlcRound(plc.get(), registers, i % 2 == 0);
  ASSERT_EQ(failures, 0);

  tribors::test::StartCountingAllocations();
  for (int i = 0; i < kRounds; ++i) {
    state.heartbeat.fetch_add(1);
    failures += PlcRound(plc.get(), registers, i % 2 == 0);
  }
  const tribors::test::AllocStats allocations = tribors::test::StopCountingAllocations();

  EXPECT_EQ(failures, 0);
  EXPECT_EQ(allocations.allocations, 0U) << allocations.bytes << " bytes";
  EXPECT_EQ(state.control.modbus_triggers.load(), 10U + kRounds / 2);
  EXPECT_GE(server.stats().requests, 4U * (20 + kRounds));
}

// Guards the test above against a counter that is not linked in or not counting.
TEST(ModbusServerAlloc, TheCounterSeesAHeapAllocation) {
  // operator new (counted with and without ASan) through a volatile pointer: not elided.
  void* (*volatile allocate)(std::size_t) = &::operator new;
  tribors::test::StartCountingAllocations();
  void* block = allocate(64);
  const tribors::test::AllocStats allocations = tribors::test::StopCountingAllocations();
  ::operator delete(block);
  EXPECT_EQ(allocations.allocations, 1U);
  EXPECT_EQ(allocations.bytes, 64U);
}

}  // namespace
}  // namespace tribors::io
