// Fault injection on the cell (issue 8): GVSP packet loss (1 %, 5 %, 10 %) from Aravis' fake
// camera under the Modbus trigger. Every trigger ends in exactly one result (match/reject, or a
// camera_timeout fault for a frame that never arrived whole), the frames it did recognize are
// bit-exact (the cell's own recording of them is compared with the images the camera sent) and
// give the recognizer's result, and their time from trigger to frame stays that of the loss-free
// run in the same test (ratio). The cell's other faults (Modbus load and garbage, kills while
// recording): tests/firmware/cell_faults_test.cpp. This one is apart because the fake camera
// binds 127.0.0.1:3956, so the tests using it run one at a time (tests/CMakeLists.txt).
// Timing is never asserted absolutely: latencies are compared with a reference run in the same
// test with generous ratios, and timeouts are seconds (a loaded 2-core machine must not flake).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "core/model/model_view.hpp"
#include "core/recognizer.hpp"
#include "drivers/camera/recording.hpp"
#include "firmware/cell.hpp"
#include "tests/support/cell_fixture.hpp"
#include "tests/support/cell_handshake.hpp"
#include "tests/support/fake_gige.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/loaded_file.hpp"
#include "tools/common/steady_clock.hpp"

namespace tribors::cell {
namespace {

constexpr std::uint16_t kMatch = static_cast<std::uint16_t>(io::ResultCode::kMatch);
constexpr std::uint16_t kFault = static_cast<std::uint16_t>(io::ResultCode::kFault);
using test::Percentile;

/// The recognizer the cell builds, for comparing results (no time budget: deterministic).
struct DirectRecognizer {
  Camera camera = tools::LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  tools::LoadedFile file{test::CachedCubeModel()};
  model::ModelView view;
  tools::SteadyClock clock;
  std::unique_ptr<Recognizer> recognizer;
  DirectRecognizer() {
    std::string error;
    if (!view.Open(file.bytes(), &error)) return;
    RecognizerLimits limits;
    limits.time_budget_ms = 0;
    recognizer = std::make_unique<Recognizer>(view, camera, limits, RecognizerOptions{}, clock);
  }
};

// ---------------------------------------------------------------------------------------------
// GVSP packet loss

struct LossRun {
  int triggers = 0, delivered = 0, faults = 0;
  int not_one_result = 0;     // triggers whose result id did not advance by exactly one
  int failed_handshakes = 0;  // READY or the result never came
  int other_fault_codes = 0;  // faults with an error other than camera_timeout / bad_frame
  std::vector<std::uint16_t> delivered_codes;  // result code of each recognized frame, in order
  std::vector<double> latency_ms;              // cell trigger -> result of the recognized frames
  std::vector<double> processing_ms;           // their PROCESSING TIME (recognition)
  // Trigger -> frame in the slot: latency minus recognition, what packet loss can delay.
  [[nodiscard]] std::vector<double> AcquisitionMs() const {
    std::vector<double> out;
    for (std::size_t i = 0; i < latency_ms.size() && i < processing_ms.size(); ++i)
      out.push_back(latency_ms[i] - processing_ms[i]);
    return out;
  }
  std::string failure;
};

/// The grab timeout of the packet-loss runs. Every trigger whose frame lost a packet waits it out
/// (about 30 per run of the test), so it is kept short; a whole frame arrives in under 100 ms
/// (measured: trigger -> frame at most 81 ms in Release).
constexpr int kLossGrabTimeoutMs = 400;

/// The cell on the fake camera losing `lost_ratio` of its GVSP packets, Modbus trigger and
/// software trigger, recording what it recognizes into `record`. Triggers until `want` frames
/// were recognized or `max_triggers` were sent.
LossRun RunWithPacketLoss(double lost_ratio, const std::string& serial, test::Pattern* pattern,
                          const std::string& record, int want, int max_triggers) {
  LossRun run;
  test::FakeCamera fake(serial, pattern, lost_ratio);
  if (!fake.running()) {
    run.failure = "the fake camera could not bind 127.0.0.1:3956";
    return run;
  }
  // 16 KiB packets: 19 per 640x480 frame, so 10 % loss still lets some frames arrive whole.
  CellConfig c = test::CubeCellConfig("loss.toml", "gige:" + serial + "?packet_size=16384");
  c.camera.timeout_ms = kLossGrabTimeoutMs;
  c.camera.reconnect_initial_ms = 200;
  c.record_frames = record;
  Cell cell(c);
  std::string error;
  if (cell.Start(&error) != kExitOk || !cell.status().online) {
    run.failure = "start: " + error + (cell.status().online ? "" : " (camera offline)");
    return run;
  }
  test::CellLoop loop(cell);
  test::PlcClient plc(cell.modbus_port());
  if (!plc.ok()) {
    run.failure = "the PLC cannot connect";
    return run;
  }
  while (run.delivered < want && run.triggers < max_triggers) {
    const test::Handshake h = plc.Trigger(10000);
    ++run.triggers;
    if (!h.ok) {
      ++run.failed_handshakes;
      run.failure = h.what;
      break;
    }
    if (!h.one_result) ++run.not_one_result;
    if (h.code == kFault) {
      ++run.faults;
      if (h.error != static_cast<std::uint16_t>(io::ErrorCode::kCameraTimeout) &&
          h.error != static_cast<std::uint16_t>(io::ErrorCode::kBadFrame))
        ++run.other_fault_codes;
      continue;
    }
    ++run.delivered;
    run.delivered_codes.push_back(h.code);
    run.processing_ms.push_back(static_cast<double>(h.processing_us) * 1e-3);
  }
  loop.Stop();
  run.latency_ms = loop.TakeLatencies();
  cell.Shutdown();  // closes the recording
  return run;
}

TEST(CellPacketLoss, GvspPacketLossEveryTriggerOneResultDeliveredFramesBitExact) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  test::Pattern pattern;
  pattern.images = test::CubeImages();
  for (const auto& image : pattern.images)
    ASSERT_EQ(image.size(), static_cast<std::size_t>(test::kW * test::kH));
  DirectRecognizer direct;
  ASSERT_NE(direct.recognizer, nullptr);
  const std::string base = "TRBL" + std::to_string(getpid() % 100000);

  LossRun reference;
  for (const double ratio : {0.0, 0.01, 0.05, 0.10}) {
    const int percent = static_cast<int>(ratio * 100 + 0.5);
    SCOPED_TRACE(std::to_string(percent) + " % GVSP packet loss");
    const std::string record = test::TempDir() + "/loss_" + std::to_string(percent) + ".trrec";
    // Until 3 frames were recognized; at 10 % loss 5-10 % of the frames arrive whole (measured),
    // so 150 triggers leave a chance below 1e-3 for none.
    const LossRun run = RunWithPacketLoss(ratio, base + "_" + std::to_string(percent), &pattern,
                                          record, ratio == 0.0 ? 8 : 3, ratio == 0.0 ? 8 : 150);
    ASSERT_TRUE(run.failure.empty()) << run.failure;
    const std::vector<double> acquisition = run.AcquisitionMs();
    std::printf(
        "loss %2d %%: %d triggers -> %d recognized, %d camera_timeout faults; recognized: "
        "trigger->result p50 %.1f ms, of it trigger->frame p50 %.1f ms max %.1f ms\n",
        percent, run.triggers, run.delivered, run.faults, Percentile(run.latency_ms, 0.5),
        Percentile(acquisition, 0.5), Percentile(acquisition, 1.0));
    EXPECT_EQ(run.not_one_result, 0) << "a trigger did not end in exactly one result";
    EXPECT_EQ(run.failed_handshakes, 0);
    EXPECT_EQ(run.triggers, run.delivered + run.faults);
    EXPECT_EQ(run.other_fault_codes, 0) << "faults other than camera_timeout / bad_frame";
    EXPECT_GE(run.delivered, 1);
    if (ratio == 0.0) {
      EXPECT_EQ(run.faults, 0) << "frames lost without packet loss";
    }
    ASSERT_EQ(run.latency_ms.size(), static_cast<std::size_t>(run.delivered));
    ASSERT_EQ(run.processing_ms.size(), static_cast<std::size_t>(run.delivered));

    // What the cell recognized, as it recorded it: whole frames, bit-exact, and the recognizer's
    // result on exactly those pixels.
    camera::RecordingReader reader;
    ASSERT_EQ(reader.open(record), 0) << reader.reason();
    ASSERT_EQ(reader.complete_records(), static_cast<std::uint64_t>(run.delivered));
    for (std::uint64_t i = 0; i < reader.complete_records(); ++i) {
      const camera::RecordedFrame f = reader.frame(i);
      ASSERT_EQ(f.status, camera::FrameStatus::kOk) << "recorded frame " << i;
      const std::vector<std::uint8_t>& want = test::Expected(pattern, f.frame_id);
      EXPECT_EQ(std::memcmp(f.pixels, want.data(), want.size()), 0)
          << "frame " << f.frame_id << " is not the image the camera sent";
      const Result r = direct.recognizer->Recognize({f.pixels, test::kW, test::kH, test::kW});
      EXPECT_EQ(run.delivered_codes[i] == kMatch, r.status == Status::kMatch)
          << "frame " << f.frame_id;
    }
    std::remove(record.c_str());

    // A recognized frame never waited out a lost one (the grab timeout), and the time from the
    // trigger to its frame is the loss-free run's (recognition time is left out: it depends on
    // the image and, under a sanitizer, on nothing the camera does).
    EXPECT_LT(Percentile(acquisition, 1.0), kLossGrabTimeoutMs)
        << "a delivered frame took a timeout";
    if (ratio == 0.0) {
      reference = run;
    } else {
      const double ref = Percentile(reference.AcquisitionMs(), 0.5);
      EXPECT_LE(Percentile(acquisition, 0.5), 3.0 * ref + 50.0) << "reference p50 " << ref;
    }
  }
}

}  // namespace
}  // namespace tribors::cell
