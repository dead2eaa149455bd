// Trigger-to-result latency of tribors-cell over Modbus TCP, against the recognition time of the
// same cycles (the baseline, measured in the same run): a PLC client on a second thread runs the
// full handshake (trigger edge -> poll until RESULT VALID with a new result id -> ack) on a
// looping replay of the real cube frames 0-99. Target: p99 latency <= recognition p99 + 5 ms.
//
//   build/release/tests/cell_latency_bench [cycles=300]
#include <modbus.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <thread>
#include <vector>

#include "drivers/io/modbus_server.hpp"
#include "firmware/cell.hpp"
#include "tests/support/cell_fixture.hpp"

namespace {

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

bool Wait(modbus_t* ctx, std::uint16_t mask, std::uint16_t want, std::uint16_t* regs) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (std::chrono::steady_clock::now() < end)
    if (modbus_read_input_registers(ctx, 0, 46, regs) == 46 && (regs[0] & mask) == want)
      return true;
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace tribors;
  using namespace tribors::io::reg;
  const int cycles = argc > 1 ? std::atoi(argv[1]) : 300;
  cell::CellConfig c =
      test::CubeCellConfig("bench", "replay:" + test::CubeRecording(0, 100) + "?pace=fast&loop=1");
  c.recognition.time_budget_ms = 25;  // the production setting
  cell::Cell cell(c);
  std::string error;
  if (cell.Start(&error) != cell::kExitOk) {
    std::fprintf(stderr, "cell_latency_bench: %s\n", error.c_str());
    return 1;
  }
  std::atomic<bool> stop{false};
  std::thread loop([&] {
    while (!stop)
      cell.Step();
  });
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", cell.modbus_port());
  if (modbus_connect(ctx) != 0) return 1;
  std::vector<double> latency_ms, recognition_ms;
  std::uint16_t regs[46];
  modbus_write_register(ctx, kControl, kCtlTriggerEnable);
  for (int k = 0; k < cycles; ++k) {
    if (!Wait(ctx, kStReady, kStReady, regs)) break;
    const auto t0 = std::chrono::steady_clock::now();
    modbus_write_register(ctx, kControl, kCtlTriggerEnable | kCtlTrigger);
    if (!Wait(ctx, kStResultValid, kStResultValid, regs)) break;
    const auto t1 = std::chrono::steady_clock::now();
    latency_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    recognition_ms.push_back(
        ((static_cast<std::uint32_t>(regs[kProcessingUs]) << 16) | regs[kProcessingUs + 1]) /
        1000.0);
    modbus_write_register(ctx, kControl, kCtlTriggerEnable | kCtlResultAck);
    Wait(ctx, kStResultValid, 0, regs);
    modbus_write_register(ctx, kControl, kCtlTriggerEnable);
  }
  stop = true;
  loop.join();
  modbus_close(ctx);
  modbus_free(ctx);
  if (latency_ms.size() != static_cast<std::size_t>(cycles)) {
    std::fprintf(stderr, "cell_latency_bench: handshake %zu timed out\n", latency_ms.size());
    return 1;
  }
  const double l50 = Percentile(latency_ms, 0.5), l99 = Percentile(latency_ms, 0.99);
  const double r50 = Percentile(recognition_ms, 0.5), r99 = Percentile(recognition_ms, 0.99);
  std::printf("cycles %d (%llu match)\n", cycles,
              static_cast<unsigned long long>(cell.counters().matches));
  std::printf("recognition      p50 %6.2f ms  p99 %6.2f ms   (baseline)\n", r50, r99);
  std::printf("trigger->result  p50 %6.2f ms  p99 %6.2f ms   (Modbus, PLC polling)\n", l50, l99);
  std::printf("p99 overhead %.2f ms (target <= 5 ms), p99 ratio %.3f: %s\n", l99 - r99, l99 / r99,
              l99 <= r99 + 5.0 ? "met" : "NOT met");
  return 0;
}
