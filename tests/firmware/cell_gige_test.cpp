// End to end over GigE Vision: Aravis' fake camera on 127.0.0.1 feeding real cube frames ->
// tribors-cell's loop (software trigger per Modbus trigger) -> results over Modbus TCP, each
// equal to the recognizer's on the frame the camera sent; the camera stopped and started again
// under the running cell (faults while it is away, results again once it is back).
#include <gtest/gtest.h>
#include <modbus.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "core/model/model_view.hpp"
#include "core/recognizer.hpp"
#include "drivers/io/modbus_server.hpp"
#include "firmware/cell.hpp"
#include "tests/support/cell_fixture.hpp"
#include "tests/support/cell_handshake.hpp"
#include "tests/support/fake_gige.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/loaded_file.hpp"
#include "tools/common/steady_clock.hpp"

namespace tribors::cell {
namespace {

bool WaitStatus(modbus_t* ctx, std::uint16_t mask, std::uint16_t want, std::uint16_t* regs) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (std::chrono::steady_clock::now() < end) {
    if (modbus_read_input_registers(ctx, 0, io::reg::kResultRegisters, regs) ==
            io::reg::kResultRegisters &&
        (regs[0] & mask) == want)
      return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}

TEST(CellGige, FakeCameraToModbusResults) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  test::Pattern pattern;
  pattern.images = test::CubeImages();
  const std::string serial = "TRBCELL" + std::to_string(getpid() % 10000);
  test::FakeCamera fake(serial, &pattern);
  ASSERT_TRUE(fake.running()) << "the fake camera could not bind 127.0.0.1:3956";

  CellConfig c = test::CubeCellConfig("gige.toml", "gige:" + serial);
  c.camera.timeout_ms = 3000;
  Cell cell(c);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  ASSERT_TRUE(cell.status().online) << "the cell did not open the fake camera";
  std::atomic<bool> stop{false};
  // Published after each Step(): the frame id of the last cycle, then the cycle count.
  std::atomic<std::uint64_t> last_frame{0}, cycles{0};
  std::thread loop([&] {
    while (!stop) {
      cell.Step();
      last_frame = cell.counters().last_frame_id;
      cycles = cell.counters().cycles;
    }
  });

  // The expected results: the recognizer on the images the camera sends.
  const Camera camera = tools::LoadCalibration(c.calibration_file);
  const tools::LoadedFile file(c.model_files[0]);
  model::ModelView view;
  ASSERT_TRUE(view.Open(file.bytes(), &error));
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  tools::SteadyClock clock;
  Recognizer direct(view, camera, limits, {}, clock);

  modbus_t* ctx = modbus_new_tcp("127.0.0.1", cell.modbus_port());
  ASSERT_EQ(modbus_connect(ctx), 0);
  std::uint16_t regs[io::reg::kResultRegisters];
  using namespace io::reg;
  ASSERT_EQ(modbus_write_register(ctx, kControl, kCtlTriggerEnable), 1);
  int matches = 0;
  for (int k = 0; k < 6; ++k) {
    SCOPED_TRACE("cycle " + std::to_string(k));
    ASSERT_TRUE(WaitStatus(ctx, kStReady, kStReady, regs));
    ASSERT_EQ(modbus_write_register(ctx, kControl, kCtlTriggerEnable | kCtlTrigger), 1);
    ASSERT_TRUE(WaitStatus(ctx, kStResultValid, kStResultValid, regs));
    ASSERT_NE(regs[kResultCode], static_cast<std::uint16_t>(io::ResultCode::kFault))
        << "error code " << regs[kErrorCode];
    for (int i = 0; i < 1000 && cycles.load() < static_cast<std::uint64_t>(k + 1); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    ASSERT_EQ(cycles.load(), static_cast<std::uint64_t>(k + 1));
    const std::vector<std::uint8_t>& img = test::Expected(pattern, last_frame.load());
    const Result r = direct.Recognize({img.data(), test::kW, test::kH, test::kW});
    EXPECT_EQ(regs[kResultCode] == static_cast<std::uint16_t>(io::ResultCode::kMatch),
              r.status == Status::kMatch);
    if (r.status == Status::kMatch) {
      ++matches;
      EXPECT_EQ(regs[kLinesMatched], r.lines_matched);
      EXPECT_NEAR(regs[kPoseSigma], 100.0 * r.vertex_sigma_px, 0.5);
      EXPECT_GT(regs[kPoseSigma], 0);
      EXPECT_NEAR(regs[kEdgeContrast], 10.0 * r.edge_contrast, 0.5);
      EXPECT_GT(regs[kEdgeContrast], 0);
    } else {
      EXPECT_EQ(regs[kPoseSigma], 0);
      EXPECT_EQ(regs[kEdgeContrast], 0);
    }
    ASSERT_EQ(modbus_write_register(ctx, kControl, kCtlTriggerEnable | kCtlResultAck), 1);
    ASSERT_TRUE(WaitStatus(ctx, kStResultValid, 0, regs));
    ASSERT_EQ(modbus_write_register(ctx, kControl, kCtlTriggerEnable), 1);
  }
  EXPECT_GE(matches, 4);
  modbus_close(ctx);
  modbus_free(ctx);
  stop = true;
  loop.join();
}

TEST(CellGige, CameraStoppedAndStartedAgainUnderTheRunningCell) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  test::Pattern pattern;
  pattern.images = test::CubeImages();
  const std::string serial = "TRBSTOP" + std::to_string(getpid() % 10000);
  auto fake = std::make_unique<test::FakeCamera>(serial, &pattern);
  ASSERT_TRUE(fake->running()) << "the fake camera could not bind 127.0.0.1:3956";

  CellConfig c = test::CubeCellConfig("gige.toml", "gige:" + serial);
  c.camera.timeout_ms = 1000;
  c.camera.reconnect_initial_ms = 200;
  c.camera.reconnect_max_ms = 1000;
  Cell cell(c);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  ASSERT_TRUE(cell.status().online);
  test::CellLoop loop(cell);
  test::PlcClient plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  using namespace io::reg;
  constexpr auto kFault = static_cast<std::uint16_t>(io::ResultCode::kFault);
  for (int k = 0; k < 3; ++k) {
    const test::Handshake h = plc.Trigger(10000);
    ASSERT_TRUE(h.ok) << h.what;
    EXPECT_TRUE(h.one_result);
    EXPECT_NE(h.code, kFault) << "error " << h.error;
  }

  // The camera goes away. Every trigger the cell still takes (READY) ends in one fault result
  // (no frame: camera_timeout; the control channel lost: camera_lost) until it goes offline.
  loop.TakeLongestStepMs();
  fake.reset();
  int faults = 0;
  std::uint16_t regs[io::reg::kResultRegisters];
  const auto lost_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  bool offline = false;
  while (!offline && std::chrono::steady_clock::now() < lost_deadline) {
    ASSERT_TRUE(plc.Read(regs));
    offline = (regs[kStatus] & kStOnline) == 0;
    if (offline || (regs[kStatus] & kStReady) == 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      continue;
    }
    const test::Handshake h = plc.Trigger(30000);  // a fault can take 12 s (see below)
    if (!h.ok) continue;  // went offline between READY and the trigger: counted as missed
    EXPECT_TRUE(h.one_result);
    EXPECT_EQ(h.code, kFault);
    EXPECT_TRUE(h.error == static_cast<std::uint16_t>(io::ErrorCode::kCameraTimeout) ||
                h.error == static_cast<std::uint16_t>(io::ErrorCode::kCameraLost))
        << "error " << h.error;
    ++faults;
  }
  ASSERT_TRUE(offline) << "the cell never noticed the camera was gone";
  // Aravis' GVCP commands to a vanished camera wait 5 x 500 ms each. None runs inside Step():
  // software triggers go through the driver's trigger thread; acquisition stop, control release
  // and the reopen attempts through the cell's recovery thread. A Step() waits at most the 1000 ms
  // grab timeout (measured: 1.0 s; before, up to 6.5 s, longer than WatchdogSec=5s).
  const double stall_ms = loop.TakeLongestStepMs();
  EXPECT_LT(stall_ms, 4500.0) << "a Step() waited for a GVCP command to the vanished camera";
  EXPECT_GE(faults, 1);
  ASSERT_TRUE(plc.WaitStatus(kStError, kStError, regs, 5000));
  EXPECT_EQ(regs[kErrorCode], static_cast<std::uint16_t>(io::ErrorCode::kCameraLost));
  EXPECT_EQ(regs[kStatus] & kStReady, 0);

  // Back, same serial: the cell reconnects by itself and delivers results again.
  fake = std::make_unique<test::FakeCamera>(serial, &pattern);
  ASSERT_TRUE(fake->running());
  ASSERT_TRUE(plc.WaitStatus(kStOnline | kStReady, kStOnline | kStReady, regs, 60000))
      << "not back online: status 0x" << std::hex << regs[kStatus] << std::dec << ", error "
      << regs[kErrorCode] << ", missed triggers " << test::PlcClient::U32(regs, kMissedTriggers);
  EXPECT_EQ(regs[kErrorCode], static_cast<std::uint16_t>(io::ErrorCode::kNone));
  EXPECT_GE(loop.reconnects(), 1u);
  // Offline and reconnecting: the loop went on ticking (the reopen attempts were elsewhere).
  const double offline_stall_ms = loop.TakeLongestStepMs();
  EXPECT_LT(offline_stall_ms, 1000.0) << "a Step() waited for a reopen attempt";
  const std::uint64_t cycles_before = loop.cycles();
  for (int k = 0; k < 3; ++k) {
    const test::Handshake h = plc.Trigger(10000);
    ASSERT_TRUE(h.ok) << h.what;
    EXPECT_TRUE(h.one_result);
    EXPECT_NE(h.code, kFault) << "error " << h.error;
  }
  loop.Stop();
  EXPECT_EQ(loop.cycles(), cycles_before + 3);
  std::printf(
      "camera away: %d fault results; longest Step() %.0f ms until offline, %.0f ms while "
      "reconnecting\n",
      faults, stall_ms, offline_stall_ms);
}

// A stop while the cell reconnects to a camera that went away: the recovery thread is inside
// Aravis' GVCP commands to the vanished camera (5 x 500 ms each). Shutdown() waited for them
// (seconds; past the service's TimeoutStopSec a SIGKILL); now it gives up after 500 ms, having
// stopped everything else, and the destructor waits for the camera call.
TEST(CellGige, ShutdownDuringAReconnectEndsWithinASecond) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  test::Pattern pattern;
  pattern.images = test::CubeImages();
  const std::string serial = "TRBSHUT" + std::to_string(getpid() % 10000);
  auto fake = std::make_unique<test::FakeCamera>(serial, &pattern);
  ASSERT_TRUE(fake->running()) << "the fake camera could not bind 127.0.0.1:3956";
  CellConfig c = test::CubeCellConfig("gige-stop.toml", "gige:" + serial);
  c.camera.timeout_ms = 1000;
  c.camera.reconnect_initial_ms = 10;
  c.camera.reconnect_max_ms = 1000;
  auto cell = std::make_unique<Cell>(c);
  std::string error;
  ASSERT_EQ(cell->Start(&error), kExitOk) << error;
  auto loop = std::make_unique<test::CellLoop>(*cell);
  test::PlcClient plc(cell->modbus_port());
  ASSERT_TRUE(plc.ok());
  ASSERT_TRUE(plc.Trigger(10000).ok);

  // The camera goes away; triggers until the cell notices (offline: the recovery thread has the
  // source and closes it, which blocks on the vanished camera).
  fake.reset();
  using namespace io::reg;
  std::uint16_t regs[io::reg::kResultRegisters];
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  bool offline = false;
  while (!offline && std::chrono::steady_clock::now() < deadline) {
    ASSERT_TRUE(plc.Read(regs));
    offline = (regs[kStatus] & kStOnline) == 0;
    if (!offline && (regs[kStatus] & kStReady) != 0) plc.Trigger(30000);
    if (!offline) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(offline) << "the cell never noticed the camera was gone";
  loop->Stop();
  loop.reset();
  const auto t0 = std::chrono::steady_clock::now();
  const bool stopped = cell->Shutdown();
  const double shutdown_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const auto t1 = std::chrono::steady_clock::now();
  cell.reset();
  const double destructor_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count();
  std::printf("Shutdown() %.0f ms (%s), then the destructor %.0f ms\n", shutdown_ms,
              stopped ? "everything stopped" : "a camera call left running", destructor_ms);
  EXPECT_LT(shutdown_ms, 1000.0);
  EXPECT_FALSE(stopped) << "the reconnect was not in a camera call: the test checks nothing";
}

}  // namespace
}  // namespace tribors::cell
