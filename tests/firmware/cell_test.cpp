// The cell loop in-process: results equal the recognizer's on the same frames, the Modbus trigger
// handshake, camera faults and recovery, start-up refusals, reload.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <modbus.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <thread>
#include <vector>

#include "core/model/model_view.hpp"
#include "core/recognizer.hpp"
#include "core/util/crc32.hpp"
#include "drivers/io/modbus_server.hpp"
#include "firmware/cell.hpp"
#include "tests/support/cell_fixture.hpp"
#include "tests/support/cell_handshake.hpp"
#include "tests/support/stderr_capture.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/loaded_file.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/refine/feature_log.hpp"

namespace tribors::cell {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

constexpr double kPi = 3.14159265358979323846;
constexpr double kAngleTolDeg = 1e-6;

CellConfig BaseConfig(const std::string& uri) {
  CellConfig c = test::CubeCellConfig("test.toml", uri);
  c.camera.timeout_ms = 2000;
  c.trigger = TriggerSource::kFreeRun;
  c.overwrite_unacknowledged = true;
  c.modbus_enabled = false;
  c.realtime.lock_memory = false;
  return c;
}

using test::StepUntil;

TEST(CellPose, IdentityExtrinsicsGiveMillimetresAndZyxAngles) {
  const std::array<double, 9> I = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const double rx = 0.3, ry = -0.4, rz = 1.1;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  double Rm[9], t[3] = {0.1, -0.02, 0.5};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      Rm[a * 3 + b] = R(a, b);
  const CellPose p = ToCellPose(I, {0, 0, 0}, Rm, t);
  EXPECT_NEAR(p.x_mm, 100.0, 1e-9);
  EXPECT_NEAR(p.y_mm, -20.0, 1e-9);
  EXPECT_NEAR(p.z_mm, 500.0, 1e-9);
  EXPECT_NEAR(p.rx_deg, rx * 180 / kPi, kAngleTolDeg);
  EXPECT_NEAR(p.ry_deg, ry * 180 / kPi, kAngleTolDeg);
  EXPECT_NEAR(p.rz_deg, rz * 180 / kPi, kAngleTolDeg);
}

TEST(CellPose, ExtrinsicsAreAppliedBeforeTheModelPose) {
  // Cell frame = camera frame turned 90 degrees about z and shifted 1 m along x.
  const std::array<double, 9> Rc = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  const double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, t[3] = {0.2, 0, 0.5};
  const CellPose p = ToCellPose(Rc, {1.0, 0, 0}, I, t);
  EXPECT_NEAR(p.x_mm, 1000.0, 1e-9);  // R_c * (0.2, 0, 0.5) = (0, 0.2, 0.5), + (1, 0, 0)
  EXPECT_NEAR(p.y_mm, 200.0, 1e-9);
  EXPECT_NEAR(p.z_mm, 500.0, 1e-9);
  EXPECT_NEAR(p.rz_deg, 90.0, kAngleTolDeg);
  EXPECT_NEAR(p.rx_deg, 0.0, kAngleTolDeg);
  EXPECT_NEAR(p.ry_deg, 0.0, kAngleTolDeg);
}

TEST(CellPose, GimbalLockReportsRxZero) {
  const std::array<double, 9> I = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitY()))
                                .toRotationMatrix();
  double Rm[9], t[3] = {0, 0, 0};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      Rm[a * 3 + b] = R(a, b);
  const CellPose p = ToCellPose(I, {0, 0, 0}, Rm, t);
  EXPECT_NEAR(p.ry_deg, 90.0, 1e-6);
  EXPECT_EQ(p.rx_deg, 0.0);
  EXPECT_NEAR(p.rz_deg, 0.5 * 180 / kPi, 1e-6);
}

TEST(Cell, FreeRunResultsEqualTheRecognizerOnTheSameFrames) {
  constexpr int kFrames = 12;
  const std::string rec = test::CubeRecording(0, kFrames);
  ASSERT_FALSE(rec.empty());
  Cell cell(BaseConfig("replay:" + rec + "?pace=fast"));
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;

  // The same model and options, straight through the recognizer.
  const Camera camera = tools::LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  const tools::LoadedFile file(test::CachedCubeModel());
  model::ModelView view;
  ASSERT_TRUE(view.Open(file.bytes(), &error)) << error;
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  RecognizerOptions options;
  tools::SteadyClock clock;
  Recognizer direct(view, camera, limits, options, clock);
  ASSERT_TRUE(direct.ok());

  int matches = 0;
  for (int f = 0; f < kFrames; ++f) {
    const std::uint32_t id = cell.status().result_id;
    ASSERT_TRUE(StepUntil(cell, [&] { return cell.status().result_id != id; })) << "frame " << f;
    const io::CellStatus s = cell.status();
    EXPECT_EQ(cell.counters().last_frame_id, static_cast<std::uint64_t>(f));
    const cv::Mat img = tools::ReadGrey(test::CubeFramePath(f));
    const Result r = direct.Recognize(tools::View(img));
    ASSERT_EQ(s.result_code == io::ResultCode::kMatch, r.status == Status::kMatch) << "frame " << f;
    EXPECT_TRUE(s.result_valid);
    EXPECT_FALSE(s.busy);
    if (r.status != Status::kMatch) {
      EXPECT_EQ(s.reject_reason, static_cast<std::uint16_t>(r.reason));
      continue;
    }
    ++matches;
    EXPECT_TRUE(s.pass);
    EXPECT_FLOAT_EQ(s.x_mm, static_cast<float>(r.camera_from_model.t.x() * 1000));
    EXPECT_FLOAT_EQ(s.y_mm, static_cast<float>(r.camera_from_model.t.y() * 1000));
    EXPECT_FLOAT_EQ(s.z_mm, static_cast<float>(r.camera_from_model.t.z() * 1000));
    EXPECT_FLOAT_EQ(s.score, r.score);
    EXPECT_EQ(s.lines_matched, r.lines_matched);
    EXPECT_EQ(s.view_class, r.view_class);
  }
  EXPECT_GE(matches, kFrames * 3 / 4);
  // The recording ends: the cell stays up, offline, with error source_ended.
  ASSERT_TRUE(StepUntil(cell, [&] { return cell.status().error_code != io::ErrorCode::kNone; }));
  EXPECT_EQ(cell.status().error_code, io::ErrorCode::kSourceEnded);
  EXPECT_FALSE(cell.status().online);
  EXPECT_FALSE(cell.status().ready);
}

/// A libmodbus client for the handshake tests.
class Plc {
 public:
  explicit Plc(int port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    modbus_set_response_timeout(ctx_, 2, 0);
    ok_ = ctx_ && modbus_connect(ctx_) == 0;
  }
  ~Plc() {
    if (ctx_) {
      modbus_close(ctx_);
      modbus_free(ctx_);
    }
  }
  bool ok() const { return ok_; }
  bool Control(std::uint16_t v) { return modbus_write_register(ctx_, io::reg::kControl, v) == 1; }
  /// JOB SELECT: true when written, false on an exception reply.
  bool Job(std::uint16_t v) { return modbus_write_register(ctx_, io::reg::kJobSelect, v) == 1; }
  /// Holding register JOB SELECT as it reads back (0xFFFF when the read fails).
  std::uint16_t JobSelect() {
    std::uint16_t v = 0xFFFF;
    return modbus_read_registers(ctx_, io::reg::kJobSelect, 1, &v) == 1 ? v : 0xFFFF;
  }
  bool Read(std::uint16_t* regs) { return modbus_read_input_registers(ctx_, 0, 46, regs) == 46; }
  std::uint32_t ResultId() {
    std::uint16_t r[46];
    if (!Read(r)) return 0xFFFFFFFF;
    return (static_cast<std::uint32_t>(r[io::reg::kResultId]) << 16) | r[io::reg::kResultId + 1];
  }
  std::uint16_t Status() {
    std::uint16_t r[46];
    return Read(r) ? r[io::reg::kStatus] : 0;
  }
  /// Polls until (status & mask) == want, at most 5 s.
  bool WaitStatus(std::uint16_t mask, std::uint16_t want) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (std::chrono::steady_clock::now() < end) {
      if ((Status() & mask) == want) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  }

 private:
  modbus_t* ctx_;
  bool ok_ = false;
};

/// Runs Step() on a thread until destroyed.
class LoopThread {
 public:
  explicit LoopThread(Cell& cell)
      : thread_([this, &cell] {
          while (!stop_)
            cell.Step();
        }) {}
  ~LoopThread() {
    stop_ = true;
    thread_.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// A Modbus-triggered cell on a replay of 12 cube frames that keeps each result until the ack.
CellConfig ModbusTriggeredReplay() {
  CellConfig c = BaseConfig("replay:" + test::CubeRecording(0, 12) + "?pace=fast");
  c.trigger = TriggerSource::kModbus;
  c.overwrite_unacknowledged = false;
  c.modbus_enabled = true;
  return c;
}

TEST(Cell, ModbusTriggerHandshakeWithoutOverwrite) {
  Cell cell(ModbusTriggeredReplay());
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  LoopThread loop(cell);
  Plc plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  using namespace io::reg;

  EXPECT_TRUE(plc.WaitStatus(kStReady | kStOnline, kStOnline));  // online, not enabled: not ready
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable));
  ASSERT_TRUE(plc.WaitStatus(kStReady, kStReady));
  const std::uint32_t id0 = plc.ResultId();
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable | kCtlTrigger));
  ASSERT_TRUE(plc.WaitStatus(kStResultValid, kStResultValid));
  EXPECT_EQ(plc.ResultId(), id0 + 1);
  // Trigger ack while the trigger bit is high; not ready until the ack.
  EXPECT_TRUE(plc.WaitStatus(kStTriggerAck | kStReady | kStBusy, kStTriggerAck));

  // A second trigger before the ack is ignored and counted: the result is not overwritten.
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable));
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable | kCtlTrigger));
  ASSERT_TRUE(plc.WaitStatus(kStError, kStError));
  EXPECT_EQ(plc.ResultId(), id0 + 1);
  std::uint16_t regs[46];
  ASSERT_TRUE(plc.Read(regs));
  EXPECT_EQ(regs[kErrorCode], static_cast<std::uint16_t>(io::ErrorCode::kTriggerOverrun));
  EXPECT_EQ(regs[kMissedTriggers + 1], 1);

  // Ack -> result valid clears, ready again; clear error clears the error.
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable | kCtlResultAck | kCtlClearError));
  ASSERT_TRUE(plc.WaitStatus(kStResultValid | kStReady | kStError, kStReady));
  // The next trigger gives the next result, with a new acquisition id.
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable));
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable | kCtlTrigger));
  ASSERT_TRUE(plc.WaitStatus(kStResultValid, kStResultValid));
  EXPECT_EQ(plc.ResultId(), id0 + 2);
  ASSERT_TRUE(plc.Read(regs));
  EXPECT_EQ(regs[kAcquisitionId + 1], 2);
  EXPECT_NE(regs[kResultCode], static_cast<std::uint16_t>(io::ResultCode::kFault));
}

// A stopping cell shows ONLINE = 0 to a polling PLC before the connection closes: the last
// status the PLC reads is offline. It used to close the connection with ONLINE = 1 the last
// thing read. The stop waits for that within its linger bound.
TEST(Cell, AStoppingCellShowsOfflineToAPollingPlcBeforeTheConnectionCloses) {
  Cell cell(ModbusTriggeredReplay());
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  std::atomic<int> online_reads{0}, last_status{-1};
  std::atomic<bool> connected{false};
  std::thread poller([&] {
    Plc plc(cell.modbus_port());
    connected = plc.ok();
    std::uint16_t regs[46];
    while (connected && plc.Read(regs)) {  // a poll every 20 ms, until the connection closes
      last_status = regs[io::reg::kStatus];
      if (regs[io::reg::kStatus] & io::reg::kStOnline) ++online_reads;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  {
    LoopThread loop(cell);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (online_reads < 3 && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }  // the loop ends first, as in tribors-cell
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(cell.Shutdown());
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  poller.join();
  EXPECT_GE(online_reads.load(), 3) << "the PLC never read ONLINE = 1";
  ASSERT_GE(last_status.load(), 0);
  EXPECT_EQ(last_status.load() & (io::reg::kStOnline | io::reg::kStReady), 0)
      << "last status read: " << last_status.load();
  EXPECT_LT(ms, 1000.0);  // at most the 250 ms linger on an idle machine
}

/// A free-running camera that delivers one fixed frame; subclasses script open() and grab().
class FixedFrameCamera : public camera::FrameSource {
 public:
  FixedFrameCamera(cv::Mat frame, const char* kind) : frame_(std::move(frame)) {
    info_.kind = kind;
  }
  int open() override {
    state_ = camera::SourceState::kOpen;
    return 0;
  }
  int configure(camera::StreamConfig& config, std::vector<std::string>*) override {
    if (int rc = BeginConfigure(config); rc != 0) return rc;
    config.width = frame_.cols;
    config.height = frame_.rows;
    config.trigger = camera::TriggerMode::kFreeRun;
    config_ = config;
    state_ = camera::SourceState::kConfigured;
    return 0;
  }
  int start() override {
    state_ = camera::SourceState::kRunning;
    return 0;
  }
  int stop() override {
    if (state_ == camera::SourceState::kRunning) state_ = camera::SourceState::kConfigured;
    return 0;
  }
  void close() override { state_ = camera::SourceState::kClosed; }

 protected:
  /// The frame into the slot, numbered `id`.
  int Deliver(camera::FrameSlot& slot, int id) {
    if (!PrepareSlot(slot)) return Fail(-ENOSPC, "%s: slot too small", info_.kind.c_str());
    for (int y = 0; y < frame_.rows; ++y)
      std::memcpy(slot.data + y * slot.stride, frame_.ptr(y),
                  static_cast<std::size_t>(frame_.cols));
    slot.frame_id = static_cast<std::uint64_t>(id);
    return 0;
  }

 private:
  cv::Mat frame_;
};

/// A camera that delivers one fixed frame, loses itself at a given grab and refuses `refusals`
/// reopen attempts before coming back. Every reopen takes `reopen_ms` (as Aravis waits for a
/// vanished GigE camera).
class FlakyCamera final : public FixedFrameCamera {
 public:
  FlakyCamera(cv::Mat frame, int fail_at, int refusals, std::atomic<int>* opens, int reopen_ms = 0)
      : FixedFrameCamera(std::move(frame), "flaky"),
        fail_at_(fail_at),
        refusals_(refusals),
        reopen_ms_(reopen_ms),
        opens_(opens) {}
  int open() override {
    const int n = (*opens_)++;
    if (n >= 1) std::this_thread::sleep_for(std::chrono::milliseconds(reopen_ms_));
    if (n >= 1 && n <= refusals_) return Fail(-ENODEV, "flaky: no device (attempt %d)", n);
    return FixedFrameCamera::open();
  }
  int grab(camera::FrameSlot& slot, int) override {
    if (state_ != camera::SourceState::kRunning) return Fail(-EPIPE, "flaky: not running");
    if (++grabs_ == fail_at_) return Fatal(-ENODEV, "flaky: cable pulled");
    return Deliver(slot, grabs_);
  }

 private:
  int fail_at_, refusals_, reopen_ms_, grabs_ = 0;
  std::atomic<int>* opens_;
};

/// A started cell on a FlakyCamera that is lost at its 3rd grab and refuses two reopens
/// (backoff 10, 20 ms), each reopen taking `reopen_ms`.
std::unique_ptr<Cell> StartFlakyCell(const cv::Mat& frame, std::atomic<int>* opens, int reopen_ms) {
  CellConfig c = BaseConfig("flaky:");
  c.camera.reconnect_initial_ms = 10;
  c.camera.reconnect_max_ms = 40;
  CellHooks hooks;
  hooks.make_source = [&frame, opens, reopen_ms](const std::string&, std::string*) {
    return std::make_unique<FlakyCamera>(frame, 3, 2, opens, reopen_ms);
  };
  auto cell = std::make_unique<Cell>(c, hooks);
  std::string error;
  EXPECT_EQ(cell->Start(&error), kExitOk) << error;
  return cell;
}

TEST(Cell, CameraLossRaisesFaultThenRecoversWithoutRestart) {
  std::atomic<int> opens{0};
  const cv::Mat frame = tools::ReadGrey(test::CubeFramePath(0));
  const std::unique_ptr<Cell> started = StartFlakyCell(frame, &opens, 0);
  Cell& cell = *started;
  ASSERT_TRUE(cell.status().online);
  // Two good frames, then the cable is pulled.
  ASSERT_TRUE(StepUntil(cell, [&] { return !cell.status().online; }));
  const io::CellStatus down = cell.status();
  EXPECT_EQ(down.error_code, io::ErrorCode::kCameraLost);
  EXPECT_TRUE(down.error);
  EXPECT_FALSE(down.ready);
  EXPECT_EQ(cell.counters().cycles, 2u);
  // Two refused reopen attempts (backoff 10, 20 ms), then it is back and frames flow again.
  ASSERT_TRUE(StepUntil(
      cell, [&] { return cell.counters().cycles >= 4; }, 10));
  const io::CellStatus up = cell.status();
  EXPECT_TRUE(up.online);
  EXPECT_EQ(up.error_code, io::ErrorCode::kNone);
  EXPECT_FALSE(up.error);
  EXPECT_EQ(cell.counters().reconnects, 1u);
  EXPECT_EQ(opens.load(), 4);  // start, two refusals, success
}

// While the camera is away (reopen attempts 10 s apart), the PLC's ack of the fault result shows
// at once: RESULT VALID goes to 0 without waiting for the next reopen attempt.
TEST(Cell, AnAckWhileTheCameraIsAwayShowsAtOnce) {
  std::atomic<int> opens{0};
  const cv::Mat frame = tools::ReadGrey(test::CubeFramePath(0));
  CellConfig c = BaseConfig("flaky:");
  c.trigger = TriggerSource::kModbus;
  c.overwrite_unacknowledged = false;
  c.modbus_enabled = true;
  c.camera.reconnect_initial_ms = 10000;
  c.camera.reconnect_max_ms = 10000;
  CellHooks hooks;
  hooks.make_source = [&frame, &opens](const std::string&, std::string*) {
    return std::make_unique<FlakyCamera>(frame, 1, 1000, &opens);
  };
  Cell cell(c, hooks);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  LoopThread loop(cell);
  Plc plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  using namespace io::reg;
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable));
  ASSERT_TRUE(plc.WaitStatus(kStReady, kStReady));
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable | kCtlTrigger));  // the first grab loses the camera
  ASSERT_TRUE(plc.WaitStatus(kStResultValid | kStOnline, kStResultValid));
  std::uint16_t regs[46];
  ASSERT_TRUE(plc.Read(regs));
  EXPECT_EQ(regs[kResultCode], static_cast<std::uint16_t>(io::ResultCode::kFault));
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable | kCtlResultAck));
  ASSERT_TRUE(plc.WaitStatus(kStResultValid, 0));  // within 5 s
  EXPECT_EQ(opens.load(), 1);                      // no reopen attempt came in between
}

TEST(Cell, SlowReopenRunsOffTheLoopThread) {
  // Each reopen blocks 700 ms; the loop must go on ticking meanwhile (heartbeat, watchdog, PLC
  // inputs): no Step() may take more than its idle wait of 100 ms plus slack.
  std::atomic<int> opens{0};
  const cv::Mat frame = tools::ReadGrey(test::CubeFramePath(0));
  const std::unique_ptr<Cell> started = StartFlakyCell(frame, &opens, 700);
  Cell& cell = *started;
  ASSERT_TRUE(StepUntil(cell, [&] { return !cell.status().online; }));
  const std::uint64_t heartbeat_before = cell.state().heartbeat.load();
  // Only the Steps that ran no recognition count: the ones after the camera is back recognize a
  // real frame, which takes a few hundred ms under a sanitizer and says nothing about the reopen.
  double longest_ms = 0;
  const auto timed_step = [&] {
    const std::uint64_t cycles_before = cell.counters().cycles;
    const auto t0 = std::chrono::steady_clock::now();
    cell.Step();
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (cell.counters().cycles == cycles_before) longest_ms = std::max(longest_ms, ms);
  };
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (cell.counters().cycles < 4 && std::chrono::steady_clock::now() < end)
    timed_step();
  ASSERT_GE(cell.counters().cycles, 4u) << "the camera never came back";
  EXPECT_EQ(opens.load(), 4);  // start, two refusals, success: 3 x 700 ms off the loop thread
  EXPECT_EQ(cell.counters().reconnects, 1u);
  EXPECT_EQ(cell.status().error_code, io::ErrorCode::kNone);
  // A Step() that waited for a reopen would take >= 700 ms; idle Steps wait <= 100 ms.
  EXPECT_LT(longest_ms, 450.0) << "a Step() waited for the camera";
  EXPECT_GE(cell.state().heartbeat.load() - heartbeat_before, 15u);  // >= 2.1 s at <= 0.1 s each
}

TEST(Cell, CameraThatNeverOpensStartsInFaultAndKeepsTrying) {
  CellConfig c = BaseConfig("flaky:");
  c.camera.reconnect_initial_ms = 10;
  c.camera.reconnect_max_ms = 20;
  std::atomic<int> opens{1};  // every open() from now on is refused (refusals = 1000)
  const cv::Mat frame = tools::ReadGrey(test::CubeFramePath(0));
  CellHooks hooks;
  hooks.make_source = [&](const std::string&, std::string*) {
    return std::make_unique<FlakyCamera>(frame, 1000, 1000, &opens);
  };
  Cell cell(c, hooks);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  EXPECT_FALSE(cell.status().online);
  EXPECT_EQ(cell.status().error_code, io::ErrorCode::kCameraLost);
  ASSERT_TRUE(StepUntil(
      cell, [&] { return opens.load() >= 6; }, 5));
  EXPECT_EQ(cell.counters().cycles, 0u);
}

TEST(Cell, StartRefusesMissingModelAndBadUri) {
  {
    CellConfig c = BaseConfig("replay:/nonexistent.trrec");
    c.model_files = {"/nonexistent/cube.trbm"};
    Cell cell(c);
    std::string error;
    EXPECT_EQ(cell.Start(&error), kExitData);
    EXPECT_THAT(error, HasSubstr("/nonexistent/cube.trbm"));
  }
  {
    CellConfig c = BaseConfig("replay:/x.trrec");
    c.calibration_file = "/nonexistent/camera.yaml";
    Cell cell(c);
    std::string error;
    EXPECT_EQ(cell.Start(&error), kExitData);
    EXPECT_THAT(error, HasSubstr("/nonexistent/camera.yaml"));
  }
  {
    CellConfig c = BaseConfig("firewire:/dev/fw0");
    Cell cell(c);
    std::string error;
    EXPECT_EQ(cell.Start(&error), kExitConfig);
    EXPECT_THAT(error, HasSubstr("camera.uri"));
  }
  {
    // A model that is not a model.
    CellConfig c = BaseConfig("replay:/x.trrec");
    c.model_files = {test::WriteTextFile("garbage.trbm", std::string(200, 'x'))};
    Cell cell(c);
    std::string error;
    EXPECT_EQ(cell.Start(&error), kExitData);
    EXPECT_THAT(error, HasSubstr("garbage.trbm"));
  }
}

// CONTROL written with the enable and the trigger bit at once (0 -> 3), and with the ack and a
// new trigger at once (1 -> 7) while a result waits: both triggers are served. They used to be
// judged against READY as it stood before the write, so they were dropped as overruns.
TEST(Cell, ATriggerWrittenTogetherWithTheEnableOrTheAckIsServed) {
  Cell cell(ModbusTriggeredReplay());
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  LoopThread loop(cell);
  Plc plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  using namespace io::reg;
  ASSERT_TRUE(plc.WaitStatus(kStOnline | kStReady, kStOnline));
  const std::uint32_t id0 = plc.ResultId();
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable | kCtlTrigger));
  ASSERT_TRUE(plc.WaitStatus(kStResultValid, kStResultValid));
  EXPECT_EQ(plc.ResultId(), id0 + 1);
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable));
  ASSERT_TRUE(plc.Control(kCtlTriggerEnable | kCtlResultAck | kCtlTrigger));
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (plc.ResultId() != id0 + 2 && std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_EQ(plc.ResultId(), id0 + 2);
  std::uint16_t regs[46];
  ASSERT_TRUE(plc.Read(regs));
  EXPECT_EQ(regs[kMissedTriggers + 1], 0);
  EXPECT_EQ(regs[kErrorCode], static_cast<std::uint16_t>(io::ErrorCode::kNone));
}

// A reload that changes the number of models changes the JOB SELECT values the Modbus server
// accepts; one to fewer models resets the job, and the register reads the job in use.
TEST(Cell, ReloadChangesTheJobSelectRangeAndResetsAJobThatIsGone) {
  const std::string rec = test::CubeRecording(0, 12);
  CellConfig c = BaseConfig("replay:" + rec + "?pace=fast&loop=1");
  c.modbus_enabled = true;
  Cell cell(c);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  Plc plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  auto loop = std::make_unique<LoopThread>(cell);
  EXPECT_FALSE(plc.Job(1));  // one model: exception 03
  EXPECT_EQ(plc.JobSelect(), 0);

  loop.reset();  // reloads run between steps, on the loop's thread
  CellConfig two = c;
  two.model_files = {test::CachedCubeModel(), test::CachedCubeModel()};
  ASSERT_TRUE(cell.Reload(two, &error)) << error;
  loop = std::make_unique<LoopThread>(cell);
  EXPECT_TRUE(plc.Job(1));
  std::uint16_t regs[46];
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (!(plc.Read(regs) && regs[io::reg::kActiveJob] == 1) &&
         std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_EQ(regs[io::reg::kActiveJob], 1);
  EXPECT_FALSE(plc.Job(2));

  loop.reset();
  ASSERT_TRUE(cell.Reload(c, &error)) << error;
  EXPECT_EQ(cell.status().job, 0);
  loop = std::make_unique<LoopThread>(cell);
  EXPECT_EQ(plc.JobSelect(), 0);
  EXPECT_FALSE(plc.Job(1));
  ASSERT_TRUE(plc.Read(regs));
  EXPECT_EQ(regs[io::reg::kActiveJob], 0);
}

TEST(Cell, ReloadKeepsTheRunningModelWhenTheNewOneIsBad) {
  const std::string rec = test::CubeRecording(0, 12);
  CellConfig c = BaseConfig("replay:" + rec + "?pace=fast&loop=1");
  Cell cell(c);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  ASSERT_TRUE(StepUntil(cell, [&] { return cell.counters().cycles >= 2; }));

  CellConfig bad = c;
  bad.model_files = {"/nonexistent/other.trbm"};
  EXPECT_FALSE(cell.Reload(bad, &error));
  EXPECT_THAT(error, HasSubstr("/nonexistent/other.trbm"));
  EXPECT_EQ(cell.status().error_code, io::ErrorCode::kReloadFailed);
  const std::uint64_t before = cell.counters().cycles;
  ASSERT_TRUE(StepUntil(cell, [&] { return cell.counters().cycles >= before + 2; }));
  EXPECT_EQ(cell.config().model_files, c.model_files);

  CellConfig good = c;
  good.model_files = {test::CachedCubeModel(), test::CachedCubeModel()};
  good.recognition.max_hypotheses = 8;
  ASSERT_TRUE(cell.Reload(good, &error)) << error;
  EXPECT_EQ(cell.status().error_code, io::ErrorCode::kNone);
  EXPECT_EQ(cell.counters().reloads, 1u);
  EXPECT_EQ(cell.config().model_files.size(), 2u);
  EXPECT_EQ(cell.config().recognition.max_hypotheses, 8);
  const std::uint64_t after = cell.counters().cycles;
  ASSERT_TRUE(StepUntil(cell, [&] { return cell.counters().cycles >= after + 2; }));
}

// A reload keeps the settings that need a restart (camera, trigger, Modbus, GPIO, recording
// files) and says so in the log for each one that changed; before, only camera.uri, the Modbus
// port and address and the GPIO chip were named, and the rest was ignored without a word.
TEST(Cell, ReloadNamesEverySettingThatNeedsARestart) {
  const std::string rec = test::CubeRecording(0, 12);
  CellConfig c = BaseConfig("replay:" + rec + "?pace=fast&loop=1");
  Cell cell(c);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  CellConfig changed = c;
  changed.camera.exposure_us = 1234;
  changed.camera.timeout_ms = 777;
  changed.modbus.word_order = io::WordOrder::kLowFirst;
  changed.modbus.unit_id = 17;
  changed.modbus.idle_timeout_ms = 5000;
  changed.gpio.debounce_us = 5;
  changed.record_frames = test::TempDir() + "/not_now.trrec";
  changed.realtime.sched_fifo_priority = 10;
  changed.recognition.max_hypotheses = 64;                         // this one applies
  changed.overlay_dir = test::TempDir() + "/reload_overlays/new";  // created by the reload
  ::testing::internal::CaptureStderr();
  ASSERT_TRUE(cell.Reload(changed, &error)) << error;
  const std::string log = ::testing::internal::GetCapturedStderr();
  for (const char* key :
       {"camera.exposure_us", "camera.timeout_ms", "modbus.word_order", "modbus.unit_id",
        "modbus.idle_timeout_ms", "gpio", "recording.frames", "realtime"})
    EXPECT_THAT(log, HasSubstr(std::string("reload: ") + key +
                               " changed; restart the service to apply it"));
  EXPECT_THAT(log, Not(HasSubstr("recognition")));
  EXPECT_EQ(cell.config().camera.timeout_ms, c.camera.timeout_ms);  // kept
  EXPECT_EQ(cell.config().modbus.unit_id, c.modbus.unit_id);
  EXPECT_EQ(cell.config().recognition.max_hypotheses, 64);
  EXPECT_EQ(cell.config().realtime.sched_fifo_priority, c.realtime.sched_fifo_priority);
  EXPECT_TRUE(std::filesystem::is_directory(changed.overlay_dir));  // as Start() does
  // An overlay directory that cannot be made fails the reload; the running config stays.
  CellConfig bad = c;
  bad.overlay_dir = "/proc/tribors_no_such/overlays";
  EXPECT_FALSE(cell.Reload(bad, &error));
  EXPECT_THAT(error, HasSubstr("overlay.dir: cannot create /proc/tribors_no_such/overlays"));
  EXPECT_EQ(cell.config().overlay_dir, changed.overlay_dir);
}

// [recording] select = "rejects" and [overlay] select = "rejects": only the frames whose result
// is a reject are recorded (bit-exact, with their frame ids) and get an overlay; `every` counts
// rejects. Frames 2, 5 and 6 of eight are blank (no segments: a reject), the others real cube
// frames (matches).
TEST(Cell, RecordsAndOverlaysOnlyTheRejectsWhenSelected) {
  const std::string path = test::TempDir() + "/cube_with_blanks.trrec";
  const std::vector<std::uint64_t> blanks = {2, 5, 6};
  {
    camera::RecordingWriter w;
    const cv::Mat f0 = tools::ReadGrey(test::CubeFramePath(0));
    ASSERT_EQ(w.open(path, f0.cols, f0.rows, camera::PixelFormat::kGrey8, {}), 0) << w.reason();
    const cv::Mat blank(f0.rows, f0.cols, CV_8UC1, cv::Scalar(128));
    for (std::uint64_t i = 0; i < 8; ++i) {
      const bool is_blank = std::find(blanks.begin(), blanks.end(), i) != blanks.end();
      const cv::Mat f =
          is_blank ? blank : tools::ReadGrey(test::CubeFramePath(static_cast<int>(i)));
      ASSERT_EQ(w.write(f.data, static_cast<std::ptrdiff_t>(f.step), i,
                        static_cast<std::int64_t>(i) * 40000000LL),
                0);
    }
    w.close();
  }
  CellConfig c = BaseConfig("replay:" + path + "?pace=fast");
  c.record_frames = test::TempDir() + "/cell_rejects.trrec";
  c.record_select = SaveSelect::kRejects;
  c.overlay_dir = test::TempDir() + "/reject_overlays";
  c.overlay_every = 2;  // every second reject: the one of frame 5
  c.overlay_select = SaveSelect::kRejects;
  std::vector<std::uint32_t> reject_ids;
  {
    Cell cell(c);
    std::string error;
    ASSERT_EQ(cell.Start(&error), kExitOk) << error;
    for (int f = 0; f < 8; ++f) {
      const std::uint32_t id = cell.status().result_id;
      ASSERT_TRUE(StepUntil(cell, [&] { return cell.status().result_id != id; })) << f;
      const bool blank = std::find(blanks.begin(), blanks.end(), f) != blanks.end();
      EXPECT_EQ(cell.status().result_code, blank ? io::ResultCode::kReject : io::ResultCode::kMatch)
          << "frame " << f;
      if (cell.status().result_code == io::ResultCode::kReject)
        reject_ids.push_back(cell.status().result_id);
    }
  }
  camera::RecordingReader reader;
  ASSERT_EQ(reader.open(c.record_frames), 0) << reader.reason();
  ASSERT_EQ(reader.complete_records(), blanks.size());
  for (std::size_t i = 0; i < blanks.size(); ++i) {
    const camera::RecordedFrame f = reader.frame(i);
    EXPECT_EQ(f.status, camera::FrameStatus::kOk);
    EXPECT_EQ(f.frame_id, blanks[i]);
    EXPECT_EQ(f.pixels[0], 128);
  }
  std::vector<std::string> overlays;
  for (const auto& e : std::filesystem::directory_iterator(c.overlay_dir))
    overlays.push_back(e.path().filename().string());
  ASSERT_EQ(reject_ids.size(), 3u);
  char want[32];
  std::snprintf(want, sizeof want, "result_%06u.png", reject_ids[1]);
  EXPECT_EQ(overlays, std::vector<std::string>{want});
}

}  // namespace
}  // namespace tribors::cell

namespace tribors::cell {
namespace {

TEST(Cell, RecordsTheFramesItProcesses) {
  const std::string rec = test::CubeRecording(0, 12);
  CellConfig c = BaseConfig("replay:" + rec + "?pace=fast");
  c.record_frames = test::TempDir() + "/cell_recorded.trrec";
  c.record_max_frames = 5;
  {
    Cell cell(c);
    std::string error;
    ASSERT_EQ(cell.Start(&error), kExitOk) << error;
    ASSERT_TRUE(StepUntil(cell, [&] { return cell.counters().cycles >= 8; }));
  }
  camera::RecordingReader reader;
  ASSERT_EQ(reader.open(c.record_frames), 0) << reader.reason();
  EXPECT_EQ(reader.complete_records(), 5u);  // max_frames ends the recording
  EXPECT_FALSE(reader.count_stale());
  const camera::RecordedFrame f = reader.frame(3);
  EXPECT_EQ(f.status, camera::FrameStatus::kOk);
  EXPECT_EQ(f.frame_id, 3u);
  const cv::Mat img = tools::ReadGrey(test::CubeFramePath(3));
  EXPECT_EQ(std::memcmp(f.pixels, img.data, img.total()), 0);
}

}  // namespace
}  // namespace tribors::cell

namespace tribors::cell {
namespace {

TEST(Cell, StartRefusesACalibrationOfAnotherImageSizeThanTheModel) {
  CellConfig c = BaseConfig("replay:/x.trrec");
  c.calibration_file =
      test::WriteTextFile("camera_320x240.yaml",
                          "%YAML:1.0\n---\nimage_width: 320\nimage_height: 240\n"
                          "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                          "   data: [ 274., 0., 160., 0., 271., 117., 0., 0., 1. ]\n");
  Cell cell(c);
  std::string error;
  EXPECT_EQ(cell.Start(&error), kExitData);
  EXPECT_THAT(error, HasSubstr(test::CachedCubeModel() +
                               ": camera: image size 320x240 differs from the model's 640x480"));
  EXPECT_THAT(error, HasSubstr("camera_320x240.yaml"));
}

// A camera of twice the model's size (its frames each pixel a 2 x 2 block of the real cube's):
// the recognizer bins the frames, and the cell reports what the recognizer gives on the frames
// themselves, with the pose sigma in the camera's pixels; its feature log holds the binned
// frames' segments, at the model's frame size, as `tribors refine` reads them.
TEST(Cell, BinsTheFramesOfACameraTwiceTheModelsSize) {
  constexpr int kFrames = 8;
  const std::string dir = test::TempDir() + "/frames_1280x960";
  std::filesystem::create_directories(dir);
  for (int f = 0; f < kFrames; ++f) {
    cv::Mat up;
    cv::resize(tools::ReadGrey(test::CubeFramePath(f)), up, {}, 2, 2, cv::INTER_NEAREST);
    char name[64];
    std::snprintf(name, sizeof name, "/frame%02d.pgm", f);
    ASSERT_TRUE(cv::imwrite(dir + name, up));
  }
  const Camera camera = tools::LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  const Camera twice = camera.Scaled(2);
  char yaml[512];
  std::snprintf(yaml, sizeof yaml,
                "%%YAML:1.0\n---\nimage_width: %d\nimage_height: %d\n"
                "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                "   data: [ %.17g, 0., %.17g, 0., %.17g, %.17g, 0., 0., 1. ]\n",
                twice.width(), twice.height(), twice.fx(), twice.cx(), twice.fy(), twice.cy());
  CellConfig c = BaseConfig("images:" + dir);
  c.calibration_file = test::WriteTextFile("camera_1280x960.yaml", yaml);
  c.record_features = test::TempDir() + "/binned_features.trfl";

  const tools::LoadedFile file(test::CachedCubeModel());
  model::ModelView view;
  std::string error;
  ASSERT_TRUE(view.Open(file.bytes(), &error)) << error;
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  tools::SteadyClock clock;
  Recognizer direct(view, camera, limits, RecognizerOptions{}, clock);
  ASSERT_TRUE(direct.ok());
  int matches = 0;
  {
    Cell cell(c);
    ASSERT_EQ(cell.Start(&error), kExitOk) << error;
    for (int f = 0; f < kFrames; ++f) {
      const std::uint32_t id = cell.status().result_id;
      ASSERT_TRUE(StepUntil(cell, [&] { return cell.status().result_id != id; })) << f;
      const io::CellStatus s = cell.status();
      const Result r = direct.Recognize(tools::View(tools::ReadGrey(test::CubeFramePath(f))));
      ASSERT_EQ(s.result_code == io::ResultCode::kMatch, r.status == Status::kMatch) << f;
      if (r.status != Status::kMatch) continue;
      ++matches;
      EXPECT_NEAR(s.x_mm, r.camera_from_model.t.x() * 1000, 1e-3) << f;
      EXPECT_NEAR(s.z_mm, r.camera_from_model.t.z() * 1000, 1e-3) << f;
      EXPECT_EQ(s.lines_matched, r.lines_matched) << f;
      EXPECT_NEAR(s.pose_sigma_px, 2 * r.vertex_sigma_px, 1e-3) << f;
    }
  }
  EXPECT_GE(matches, kFrames * 3 / 4);
  const tools::FeatureLog log = tools::LoadFeatureLog(c.record_features, false);
  EXPECT_EQ(log.info.image_width, 640);
  EXPECT_EQ(log.info.image_height, 480);
  EXPECT_EQ(static_cast<int>(log.frames.size()), matches);
}

// [recording] features: a feature log record per match, the same record `tribors detect
// --features` writes for the frame (the same recognizer, FillFeatureFrame), tied to the model by
// its CRC; readable by `tribors refine` (LoadFeatureLog).
TEST(Cell, WritesAFeatureLogRecordForEveryMatch) {
  constexpr int kFrames = 10;
  const std::string rec = test::CubeRecording(0, kFrames);
  CellConfig c = BaseConfig("replay:" + rec + "?pace=fast");
  c.record_features = test::TempDir() + "/cell_features.trfl";
  std::vector<std::uint64_t> matched;
  {
    Cell cell(c);
    std::string error;
    ASSERT_EQ(cell.Start(&error), kExitOk) << error;
    for (int f = 0; f < kFrames; ++f) {
      const std::uint32_t id = cell.status().result_id;
      ASSERT_TRUE(StepUntil(cell, [&] { return cell.status().result_id != id; })) << f;
      if (cell.status().result_code == io::ResultCode::kMatch)
        matched.push_back(static_cast<std::uint64_t>(f));
    }
  }  // Shutdown() closes the log
  ASSERT_GE(matched.size(), 5u);
  const tools::FeatureLog log = tools::LoadFeatureLog(c.record_features, false);
  const tools::LoadedFile model_file(test::CachedCubeModel());
  EXPECT_EQ(log.info.model_crc, Crc32(model_file.bytes().data(), model_file.bytes().size()));
  EXPECT_EQ(log.info.image_width, 640);
  ASSERT_EQ(log.frames.size(), matched.size());

  const Camera camera = tools::LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  model::ModelView view;
  std::string error;
  ASSERT_TRUE(view.Open(model_file.bytes(), &error)) << error;
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  tools::SteadyClock clock;
  Recognizer direct(view, camera, limits, RecognizerOptions{}, clock);
  std::vector<std::uint32_t> order(4096), index(4096);
  for (std::size_t i = 0; i < matched.size(); ++i) {
    const tools::FeatureFrame& got = log.frames[i];
    EXPECT_EQ(got.frame_id, matched[i]);
    EXPECT_EQ(got.image, "frame " + std::to_string(matched[i]));
    const Result r = direct.Recognize(
        tools::View(tools::ReadGrey(test::CubeFramePath(static_cast<int>(matched[i])))));
    tools::FeatureFrame want;
    int dropped = 0;
    tools::FillFeatureFrame(got.image, got.frame_id, r, direct.last_segments(),
                            direct.last_matches(), order, index, &want, &dropped);
    ASSERT_EQ(got.segments.size(), want.segments.size()) << i;
    for (std::size_t s = 0; s < want.segments.size(); ++s)
      EXPECT_FLOAT_EQ(static_cast<float>(got.segments[s].x1),
                      static_cast<float>(want.segments[s].x1));
    ASSERT_EQ(got.matches.size(), want.matches.size()) << i;
    for (std::size_t k = 0; k < want.matches.size(); ++k) {
      EXPECT_EQ(got.matches[k].edge, want.matches[k].edge);
      EXPECT_EQ(got.matches[k].segment, want.matches[k].segment);
    }
    EXPECT_NEAR(got.camera_from_model.t.z(), r.camera_from_model.t.z(), 1e-9);
  }

  // A log that cannot be created is a config error naming the key and the path.
  CellConfig bad = c;
  bad.record_features = "/nonexistent/dir/features.trfl";
  Cell refused(bad);
  EXPECT_EQ(refused.Start(&error), kExitConfig);
  EXPECT_THAT(error, HasSubstr("test.toml: recording.features: /nonexistent/dir/features.trfl"));
}

// A reload that keeps the model keeps its feature log going (a log is tied to its model's CRC);
// with two jobs (two model files) the logs are <stem>.job<N><ext>, each with its own header.
TEST(Cell, FeatureLogsFollowTheirModelThroughAReloadAndArePerJob) {
  const std::string rec = test::CubeRecording(0, 12);
  CellConfig c = BaseConfig("replay:" + rec + "?pace=fast&loop=1");
  c.record_features = test::TempDir() + "/reload_features.trfl";
  std::uint64_t matches = 0;
  {
    Cell cell(c);
    std::string error;
    ASSERT_EQ(cell.Start(&error), kExitOk) << error;
    ASSERT_TRUE(StepUntil(cell, [&] { return cell.counters().cycles >= 3; }));
    CellConfig again = c;
    again.recognition.max_hypotheses = 64;
    ASSERT_TRUE(cell.Reload(again, &error)) << error;
    const std::uint64_t after = cell.counters().cycles;
    ASSERT_TRUE(StepUntil(cell, [&] { return cell.counters().cycles >= after + 3; }));
    matches = cell.counters().matches;
  }
  ASSERT_GE(matches, 4u);
  EXPECT_EQ(tools::LoadFeatureLog(c.record_features, false).frames.size(), matches);

  CellConfig two = c;
  two.model_files = {test::CachedCubeModel(), test::CachedCubeModel()};
  two.record_features = test::TempDir() + "/jobs.trfl";
  {
    Cell cell(two);
    std::string error;
    ASSERT_EQ(cell.Start(&error), kExitOk) << error;
    ASSERT_TRUE(StepUntil(cell, [&] { return cell.counters().cycles >= 2; }));
    matches = cell.counters().matches;
  }
  EXPECT_EQ(tools::LoadFeatureLog(test::TempDir() + "/jobs.job0.trfl", false).frames.size(),
            matches);
  EXPECT_EQ(tools::LoadFeatureLog(test::TempDir() + "/jobs.job1.trfl", false).frames.size(), 0u);
}

TEST(Cell, StartRefusesASearchRegionOutsideTheCalibrationsFrame) {
  CellConfig c = BaseConfig("replay:/x.trrec");
  c.recognition.region = {500, 400, 200, 100};
  Cell cell(c);
  std::string error;
  EXPECT_EQ(cell.Start(&error), kExitConfig);
  EXPECT_THAT(error, HasSubstr("test.toml: recognition.region: [500, 400, 200, 100] is not inside "
                               "the 640x480 frame"));
  EXPECT_THAT(error, HasSubstr("camera.yaml"));
}

/// A free-running camera that delivers its fixed frame at every grab.
class SteadyCamera final : public FixedFrameCamera {
 public:
  using FixedFrameCamera::FixedFrameCamera;
  int grab(camera::FrameSlot& slot, int) override { return Deliver(slot, next_++); }

 private:
  int next_ = 0;
};

// A camera whose frames are not the calibration's size is a runtime fault (camera_config): the
// cell retries with backoff and never recognizes a frame of the wrong size. A recording of the
// wrong size is refused at the start (it will not change by waiting; it used to retry forever).
TEST(Cell, CameraFrameSizeOtherThanTheCalibrationIsACameraConfigFault) {
  const cv::Mat small(240, 320, CV_8UC1, cv::Scalar(128));
  CellConfig c = BaseConfig("small:");
  c.camera.reconnect_initial_ms = 10;
  c.camera.reconnect_max_ms = 20;
  CellHooks hooks;
  hooks.make_source = [&](const std::string&, std::string*) {
    return std::make_unique<SteadyCamera>(small, "small");
  };
  {
    Cell cell(c, hooks);
    std::string error;
    ASSERT_EQ(cell.Start(&error), kExitOk) << error;  // a runtime fault, not a start failure
    EXPECT_FALSE(cell.status().online);
    EXPECT_TRUE(cell.status().error);
    EXPECT_EQ(cell.status().error_code, io::ErrorCode::kCameraConfig);
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(300);
    while (std::chrono::steady_clock::now() < end)
      cell.Step();
    EXPECT_EQ(cell.counters().cycles, 0u);
    EXPECT_FALSE(cell.status().online);
    EXPECT_EQ(cell.status().error_code, io::ErrorCode::kCameraConfig);
  }

  const std::string rec = test::TempDir() + "/small_320x240.trrec";
  {
    camera::RecordingWriter w;
    ASSERT_EQ(w.open(rec, 320, 240, camera::PixelFormat::kGrey8, camera::RecordingMetadata{}), 0)
        << w.reason();
    const std::vector<std::uint8_t> px(320 * 240, 128);
    for (int i = 0; i < 3; ++i)
      ASSERT_EQ(w.write(px.data(), 320, static_cast<std::uint64_t>(i), i * 40000000LL), 0);
    w.close();
  }
  Cell cell(BaseConfig("replay:" + rec + "?pace=fast"));
  std::string error;
  EXPECT_EQ(cell.Start(&error), kExitConfig);
  EXPECT_THAT(error, HasSubstr("camera.uri: delivers 320x240, the calibration "));
  EXPECT_THAT(error, HasSubstr("expects 640x480"));
}

/// A camera on its own hardware trigger: a frame for each Pulse() (the trigger line firing),
/// nothing in between.
class HardwareTriggerCamera final : public FixedFrameCamera {
 public:
  explicit HardwareTriggerCamera(cv::Mat frame) : FixedFrameCamera(std::move(frame), "hw") {}
  int configure(camera::StreamConfig& config, std::vector<std::string>* adjustments) override {
    const camera::TriggerMode wanted = config.trigger;
    if (int rc = FixedFrameCamera::configure(config, adjustments); rc != 0) return rc;
    config.trigger = wanted;
    config_ = config;
    return 0;
  }
  void Pulse() { pulses_.fetch_add(1); }
  int grab(camera::FrameSlot& slot, int timeout_ms) override {
    if (state_ != camera::SourceState::kRunning) return Fail(-EPIPE, "hw: not running");
    if (pulses_.load() == 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(std::min(timeout_ms, 20)));
      ++stats_.timeouts;
      return -ETIMEDOUT;
    }
    pulses_.fetch_sub(1);
    return Deliver(slot, ++frames_);
  }

 private:
  std::atomic<int> pulses_{0};
  int frames_ = 0;
};

// trigger.mode = "camera" with overwrite_unacknowledged = false: a frame that comes while the
// last result is unacknowledged is a missed trigger (trigger_overrun), the result stays; the ack
// shows between frames, though no frame comes (a Step waited camera.timeout_ms before and
// published nothing), and the next frame gives the next result.
TEST(Cell, CameraTriggerModeKeepsAnUnacknowledgedResultAndShowsTheAckBetweenFrames) {
  CellConfig c = BaseConfig("hw:");
  c.trigger = TriggerSource::kCamera;
  c.overwrite_unacknowledged = false;
  c.modbus_enabled = true;
  c.camera.timeout_ms = 10000;
  const cv::Mat frame = tools::ReadGrey(test::CubeFramePath(0));
  HardwareTriggerCamera* camera = nullptr;
  CellHooks hooks;
  hooks.make_source = [&](const std::string&, std::string*) {
    auto source = std::make_unique<HardwareTriggerCamera>(frame);
    camera = source.get();
    return source;
  };
  Cell cell(c, hooks);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  ASSERT_NE(camera, nullptr);
  LoopThread loop(cell);
  Plc plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  using namespace io::reg;
  ASSERT_TRUE(plc.WaitStatus(kStOnline | kStReady, kStOnline | kStReady));
  const std::uint32_t id0 = plc.ResultId();
  camera->Pulse();
  ASSERT_TRUE(plc.WaitStatus(kStResultValid, kStResultValid));
  EXPECT_EQ(plc.ResultId(), id0 + 1);
  camera->Pulse();  // not acknowledged yet: missed
  ASSERT_TRUE(plc.WaitStatus(kStError, kStError));
  std::uint16_t regs[46];
  ASSERT_TRUE(plc.Read(regs));
  EXPECT_EQ(regs[kErrorCode], static_cast<std::uint16_t>(io::ErrorCode::kTriggerOverrun));
  EXPECT_EQ(regs[kMissedTriggers + 1], 1);
  EXPECT_EQ(plc.ResultId(), id0 + 1);
  // The ack and the clear show with no frame coming (within WaitStatus' 5 s, before the 10 s
  // camera timeout).
  ASSERT_TRUE(plc.Control(kCtlResultAck | kCtlClearError));
  ASSERT_TRUE(plc.WaitStatus(kStResultValid | kStError | kStReady, kStReady));
  ASSERT_TRUE(plc.Control(0));
  camera->Pulse();
  ASSERT_TRUE(plc.WaitStatus(kStResultValid, kStResultValid));
  EXPECT_EQ(plc.ResultId(), id0 + 2);
}

/// A camera that is there but cannot do what the config asks (configure() -> -ENOTSUP, as a GigE
/// camera without a Mono format or without a software trigger answers).
class UnfitCamera final : public FixedFrameCamera {
 public:
  explicit UnfitCamera(cv::Mat frame) : FixedFrameCamera(std::move(frame), "unfit") {}
  int configure(camera::StreamConfig&, std::vector<std::string>*) override {
    return Fail(-ENOTSUP, "unfit: offers no Mono8/10/12/16 pixel format");
  }
  int grab(camera::FrameSlot&, int) override { return Fail(-EPIPE, "unfit: not running"); }
};

TEST(Cell, ACameraThatCannotDoWhatTheConfigAsksIsACameraConfigFault) {
  CellConfig c = BaseConfig("unfit:");
  c.camera.reconnect_initial_ms = 10;
  c.camera.reconnect_max_ms = 20;
  const cv::Mat frame = tools::ReadGrey(test::CubeFramePath(0));
  CellHooks hooks;
  hooks.make_source = [&](const std::string&, std::string*) {
    return std::make_unique<UnfitCamera>(frame);
  };
  Cell cell(c, hooks);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  EXPECT_FALSE(cell.status().online);
  EXPECT_EQ(cell.status().error_code, io::ErrorCode::kCameraConfig);  // was camera_lost
  // The reopen attempts (on the recovery thread) report the same.
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(300);
  while (std::chrono::steady_clock::now() < end)
    cell.Step();
  EXPECT_EQ(cell.status().error_code, io::ErrorCode::kCameraConfig);
}

/// A camera whose grabs the test scripts: frames, nothing within the timeout, or one corrupt
/// frame (-EBADMSG, what a replay with a bad CRC or an unreadable image gives).
class ScriptedCamera final : public FixedFrameCamera {
 public:
  enum Mode { kFrames, kTimeOut, kCorruptOnce, kCorruptAlways };
  ScriptedCamera(cv::Mat frame, std::atomic<int>* mode)
      : FixedFrameCamera(std::move(frame), "scripted"), mode_(mode) {
    info_.finite = true;  // nothing queued to drain before a trigger
  }
  int grab(camera::FrameSlot& slot, int timeout_ms) override {
    if (state_ != camera::SourceState::kRunning) return Fail(-EPIPE, "scripted: not running");
    ++grabs_;
    if (mode_->load() == kTimeOut) {
      std::this_thread::sleep_for(std::chrono::milliseconds(std::min(timeout_ms, 20)));
      ++stats_.timeouts;
      return -ETIMEDOUT;
    }
    if (mode_->load() == kCorruptAlways) {
      ++stats_.bad;
      return Fail(-EBADMSG, "scripted: frame %d: the image is 1280x1024, the configuration 640x480",
                  grabs_);
    }
    if (mode_->exchange(kFrames) == kCorruptOnce) {
      ++stats_.bad;
      return Fail(-EBADMSG, "scripted: frame %d: payload CRC mismatch", grabs_);
    }
    return Deliver(slot, grabs_);
  }

 private:
  std::atomic<int>* mode_;
  int grabs_ = 0;
};

/// A Modbus-triggered cell (grab timeout 200 ms, results not overwritten) whose camera is a
/// ScriptedCamera of cube frame 0 doing what `mode` says. Outlives the Cell made from it.
struct ScriptedCell {
  explicit ScriptedCell(std::atomic<int>* mode)
      : config(BaseConfig("scripted:")), frame(tools::ReadGrey(test::CubeFramePath(0))) {
    config.camera.timeout_ms = 200;
    config.trigger = TriggerSource::kModbus;
    config.overwrite_unacknowledged = false;
    config.modbus_enabled = true;
    hooks.make_source = [this, mode](const std::string&, std::string*) {
      return std::make_unique<ScriptedCamera>(frame, mode);
    };
  }
  CellConfig config;
  cv::Mat frame;
  CellHooks hooks;
};

TEST(Cell, TimeoutAndCorruptFrameEndTheirTriggersInAFaultAndTheNextFrameClearsIt) {
  std::atomic<int> mode{ScriptedCamera::kFrames};
  const ScriptedCell scripted(&mode);
  const CellConfig& c = scripted.config;
  Cell cell(c, scripted.hooks);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  test::CellLoop loop(cell);
  test::PlcClient plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  constexpr auto kFault = static_cast<std::uint16_t>(io::ResultCode::kFault);
  constexpr auto kNone = static_cast<std::uint16_t>(io::ErrorCode::kNone);

  test::Handshake h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_NE(h.code, kFault);
  EXPECT_EQ(h.error, kNone);

  // No frame within camera.timeout_ms: one FAULT result with camera_timeout; still online.
  mode = ScriptedCamera::kTimeOut;
  h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_TRUE(h.one_result);
  EXPECT_EQ(h.code, kFault);
  EXPECT_EQ(h.error, static_cast<std::uint16_t>(io::ErrorCode::kCameraTimeout));
  std::uint16_t regs[46];
  ASSERT_TRUE(plc.Read(regs));
  EXPECT_NE(regs[io::reg::kStatus] & io::reg::kStOnline, 0);

  // A corrupt frame: one FAULT result with bad_frame.
  mode = ScriptedCamera::kCorruptOnce;
  h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_TRUE(h.one_result);
  EXPECT_EQ(h.code, kFault);
  EXPECT_EQ(h.error, static_cast<std::uint16_t>(io::ErrorCode::kBadFrame));

  // The next good frame is recognized and clears the error by itself.
  h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_TRUE(h.one_result);
  EXPECT_NE(h.code, kFault);
  EXPECT_EQ(h.error, kNone);
  loop.Stop();
}

// A camera that sends only frames of another kind (its region changed by another program) does
// so at its frame rate: every trigger ends in a FAULT with bad_frame, and the log says so at the
// 1st and the 10th bad frame in a row, not at each one. A good frame starts the count again.
TEST(Cell, BadFramesInARowAreEachAFaultAndLoggedAtTheFirstAndTheTenth) {
  std::atomic<int> mode{ScriptedCamera::kCorruptAlways};
  const ScriptedCell scripted(&mode);
  Cell cell(scripted.config, scripted.hooks);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  test::StderrToFile log(test::TempDir() + "/cell_bad_frames.log");
  test::CellLoop loop(cell);
  test::PlcClient plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  constexpr auto kFault = static_cast<std::uint16_t>(io::ResultCode::kFault);
  for (int i = 0; i < 12; ++i) {
    const test::Handshake h = plc.Trigger(5000);
    ASSERT_TRUE(h.ok) << i << ": " << h.what;
    EXPECT_EQ(h.code, kFault) << i;
    EXPECT_EQ(h.error, static_cast<std::uint16_t>(io::ErrorCode::kBadFrame)) << i;
  }
  mode = ScriptedCamera::kFrames;
  test::Handshake h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_NE(h.code, kFault);
  mode = ScriptedCamera::kCorruptAlways;
  h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_EQ(h.code, kFault);
  loop.Stop();
  const std::string text = log.text();
  EXPECT_EQ(test::Count(text, "the image is 1280x1024, the configuration 640x480"), 3) << text;
  EXPECT_EQ(test::Count(text, "10 bad frames in a row, the last: scripted: frame"), 1) << text;
  EXPECT_EQ(test::Count(text, "bad frames in a row"), 1) << text;
}

// The error register holds one code. A standing condition (here reload_failed; recording_failed
// works the same) under a camera timeout: the good frame after the timeout cleared the register
// to 0, and the PLC never heard of the failed reload again. Now the standing code comes back;
// CLEAR ERROR ends it.
TEST(Cell, AStandingErrorComesBackAfterACameraErrorClearsItself) {
  std::atomic<int> mode{ScriptedCamera::kFrames};
  const ScriptedCell scripted(&mode);
  const CellConfig& c = scripted.config;
  Cell cell(c, scripted.hooks);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  CellConfig bad = c;
  bad.model_files = {"/nonexistent/other.trbm"};
  EXPECT_FALSE(cell.Reload(bad, &error));
  auto loop = std::make_unique<test::CellLoop>(cell);
  test::PlcClient plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  constexpr auto kFault = static_cast<std::uint16_t>(io::ResultCode::kFault);
  constexpr auto kReloadFailed = static_cast<std::uint16_t>(io::ErrorCode::kReloadFailed);

  test::Handshake h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_NE(h.code, kFault);
  EXPECT_EQ(h.error, kReloadFailed);
  mode = ScriptedCamera::kTimeOut;
  h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_EQ(h.code, kFault);
  EXPECT_EQ(h.error, static_cast<std::uint16_t>(io::ErrorCode::kCameraTimeout));
  mode = ScriptedCamera::kFrames;
  h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_NE(h.code, kFault);
  EXPECT_EQ(h.error, kReloadFailed) << "the standing error was lost with the camera timeout";

  // CLEAR ERROR ends it, and the next camera error clears to 0.
  std::uint16_t regs[46];
  ASSERT_TRUE(plc.Control(io::reg::kCtlTriggerEnable | io::reg::kCtlClearError));
  ASSERT_TRUE(plc.Control(io::reg::kCtlTriggerEnable));
  ASSERT_TRUE(plc.WaitStatus(io::reg::kStError, 0, regs, 5000));
  mode = ScriptedCamera::kTimeOut;
  h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  mode = ScriptedCamera::kFrames;
  h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_EQ(h.error, static_cast<std::uint16_t>(io::ErrorCode::kNone));
  loop->Stop();
}

/// A live camera in software trigger mode: each trigger() queues one frame numbered by the
/// trigger, except the frame of trigger `late_at`, which arrives `late_ms` after its trigger
/// (after camera.timeout_ms, as a GigE frame delayed by resends does).
class LateFrameCamera final : public FixedFrameCamera {
 public:
  LateFrameCamera(cv::Mat frame, int late_at, int late_ms)
      : FixedFrameCamera(std::move(frame), "late"), late_at_(late_at), late_ms_(late_ms) {}
  int configure(camera::StreamConfig& config, std::vector<std::string>* adjustments) override {
    const camera::TriggerMode wanted = config.trigger;
    if (int rc = FixedFrameCamera::configure(config, adjustments); rc != 0) return rc;
    config.trigger = wanted;  // software trigger accepted
    config_ = config;
    return 0;
  }
  int trigger() override {
    if (++triggers_ == late_at_)
      late_due_ = std::chrono::steady_clock::now() + std::chrono::milliseconds(late_ms_);
    else
      queue_.push_back(triggers_);
    return 0;
  }
  int grab(camera::FrameSlot& slot, int timeout_ms) override {
    if (state_ != camera::SourceState::kRunning) return Fail(-EPIPE, "late: not running");
    if (late_due_ && std::chrono::steady_clock::now() >= *late_due_) {
      queue_.push_back(late_at_);
      late_due_.reset();
    }
    if (queue_.empty()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(std::min(timeout_ms, 20)));
      ++stats_.timeouts;
      return -ETIMEDOUT;
    }
    const int id = queue_.front();
    queue_.erase(queue_.begin());
    return Deliver(slot, id);
  }

 private:
  int late_at_, late_ms_, triggers_ = 0;
  std::optional<std::chrono::steady_clock::time_point> late_due_;
  std::vector<int> queue_;
};

TEST(Cell, AFrameThatArrivesAfterItsTriggerTimedOutIsNotTakenForTheNextTrigger) {
  CellConfig c = BaseConfig("late:");
  c.camera.timeout_ms = 200;
  c.trigger = TriggerSource::kModbus;
  c.overwrite_unacknowledged = false;
  c.modbus_enabled = true;
  const cv::Mat frame = tools::ReadGrey(test::CubeFramePath(0));
  CellHooks hooks;
  hooks.make_source = [&](const std::string&, std::string*) {
    return std::make_unique<LateFrameCamera>(frame, 2, 250);
  };
  Cell cell(c, hooks);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  test::CellLoop loop(cell);
  test::PlcClient plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  constexpr auto kFault = static_cast<std::uint16_t>(io::ResultCode::kFault);

  // Trigger 1: its own frame. Trigger 2: no frame in time, a camera_timeout fault.
  test::Handshake h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_NE(h.code, kFault);
  h = plc.Trigger(5000);
  ASSERT_TRUE(h.ok) << h.what;
  EXPECT_EQ(h.code, kFault);
  EXPECT_EQ(h.error, static_cast<std::uint16_t>(io::ErrorCode::kCameraTimeout));
  // Frame 2 arrives 250 ms after its trigger, before the PLC's next one.
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  // Triggers 3 and 4: each gets its own frame, not the one before it.
  for (int n = 3; n <= 4; ++n) {
    h = plc.Trigger(5000);
    ASSERT_TRUE(h.ok) << h.what;
    EXPECT_NE(h.code, kFault);
    // Frames recognized so far: 1, then 3 and 4 (the loop stores the frame id before the count).
    const std::uint64_t cycles = static_cast<std::uint64_t>(n - 1);
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (loop.cycles() < cycles && std::chrono::steady_clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    ASSERT_EQ(loop.cycles(), cycles);
    EXPECT_EQ(loop.last_frame_id(), static_cast<std::uint64_t>(n));
  }
  loop.Stop();
}

}  // namespace
}  // namespace tribors::cell
