// The cell's side of the GPIO driver (Cell::Step's CheckGpio) against the fake chip of
// tests/support/fake_gpiod.hpp: a failed output write becomes error gpio_failed for the PLC and
// one log line, and result pulses that come faster than gpio.pulse_ms are logged at the 1st,
// 10th, 100th, ... one. The driver's own behaviour is gpio_fake_chip_test's.
#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <vector>

#include "firmware/cell.hpp"
#include "tests/support/cell_fixture.hpp"
#include "tests/support/fake_gpiod.hpp"
#include "tests/support/stderr_capture.hpp"
#include "tests/support/test_paths.hpp"

namespace tribors::cell {
namespace {

namespace fg = tribors::test::fake_gpiod;
using test::StepUntil;

using test::Count;
using test::StderrToFile;

constexpr unsigned kReady = 1, kReject = 2, kFault = 3, kPass = 5;

class CellGpio : public ::testing::Test {
 protected:
  void SetUp() override { fg::ResetFake(); }
  void TearDown() override { fg::ResetFake(); }

  /// Free run over a looped replay of 12 cube frames, with the fake chip's outputs.
  static CellConfig Config(int pulse_ms) {
    CellConfig c = test::CubeCellConfig(
        "gpio.toml", "replay:" + test::CubeRecording(0, 12) + "?pace=fast&loop=1");
    c.camera.timeout_ms = 2000;
    c.trigger = TriggerSource::kFreeRun;
    c.overwrite_unacknowledged = true;
    c.modbus_enabled = false;
    c.realtime.lock_memory = false;
    c.gpio.backend = "gpiod";
    c.gpio.chip = "gpiochip0";
    c.gpio.outputs[static_cast<int>(io::GpioOutput::kReady)].offset = kReady;
    c.gpio.outputs[static_cast<int>(io::GpioOutput::kReject)].offset = kReject;
    c.gpio.outputs[static_cast<int>(io::GpioOutput::kFault)].offset = kFault;
    c.gpio.outputs[static_cast<int>(io::GpioOutput::kPass)].name = "PASS_OUT";
    c.gpio.pulse_ms = pulse_ms;
    return c;
  }
};

TEST_F(CellGpio, AFailedOutputWriteIsErrorGpioFailedAndOneLogLine) {
  StderrToFile log(test::TempDir() + "/cell_gpio_fail.log");
  Cell cell(Config(1));
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  ASSERT_TRUE(StepUntil(cell, [&] { return cell.counters().matches >= 3; }));
  EXPECT_EQ(cell.status().error_code, io::ErrorCode::kNone);
  {
    std::lock_guard lock(fg::g_mutex);
    // Every output write fails from now on: a PASS pulse may be restarted without a write
    // while results come faster than pulse_ms, but READY and the pulse ends are written.
    for (const unsigned line : {kReady, kReject, kFault, kPass})
      fg::g_chip.lines[line].set_errno = EIO;
  }
  ASSERT_TRUE(
      StepUntil(cell, [&] { return cell.status().error_code == io::ErrorCode::kGpioFailed; }))
      << "error code " << static_cast<int>(cell.status().error_code);
  EXPECT_TRUE(cell.status().error);
  // Results go on, and the failure is logged once, not once a step or a result.
  const std::uint64_t matches = cell.counters().matches;
  ASSERT_TRUE(StepUntil(cell, [&] { return cell.counters().matches >= matches + 5; }));
  EXPECT_EQ(cell.status().error_code, io::ErrorCode::kGpioFailed);
  cell.Shutdown();
  const std::string text = log.text();
  EXPECT_EQ(Count(text, "gpio: Input/output error (gpiochip0)"), 1) << text;
}

TEST_F(CellGpio, PulsesFasterThanPulseMsAreLoggedAtTheFirstAndTheTenth) {
  StderrToFile log(test::TempDir() + "/cell_gpio_cut.log");
  Cell cell(Config(10000));  // every result comes within the 10 s pulse of the one before
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  ASSERT_TRUE(StepUntil(cell, [&] { return cell.counters().cycles >= 14; }));
  cell.Shutdown();
  const std::string text = log.text();
  // One line per decade of the count (the 1st to 9th, then the 10th to 99th), not one a result:
  // the driver's thread counts, the loop looks between cycles, so the first line may say 2.
  std::vector<long> counts;
  for (std::size_t at = text.find("gpio: "); at != std::string::npos;
       at = text.find("gpio: ", at + 1)) {
    const std::size_t end = text.find(" result pulses merged or cut short", at);
    if (end == std::string::npos || end > text.find('\n', at)) continue;
    counts.push_back(std::stol(text.substr(at + 6, end - at - 6)));
  }
  ASSERT_EQ(counts.size(), 2u) << text;
  EXPECT_GE(counts[0], 1);
  EXPECT_LE(counts[0], 9);
  EXPECT_GE(counts[1], 10);
  EXPECT_LE(counts[1], 99);
  EXPECT_NE(text.find("make pulse_ms shorter than the time between triggers"), std::string::npos);
  EXPECT_EQ(cell.status().error_code, io::ErrorCode::kNone);  // a warning, not an error
}

}  // namespace
}  // namespace tribors::cell
