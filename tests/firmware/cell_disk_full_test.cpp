// The disk filling up while tribors-cell records its frames (tests/support/cell_child.hpp runs it
// as a child process): a 2 MiB tmpfs in a private mount namespace of the child (ENOSPC; skipped
// where mounting is not permitted, which is why these tests have their own executable: one skip
// marks the whole ctest as skipped), RLIMIT_FSIZE with SIGXFSZ ignored (EFBIG; runs anywhere),
// and a disk already full at start. The cell keeps answering every trigger, logs the recording
// fault, and the recording plays up to its last complete frame (RecordingReader, `tribors
// recording info`, the replay source), each complete frame bit-exact.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "firmware/cell.hpp"
#include "tests/support/cell_child.hpp"
#include "tests/support/cell_fixture.hpp"
#include "tests/support/cell_handshake.hpp"
#include "tools/refine/feature_log.hpp"

namespace tribors::cell {
namespace {

using test::CellChild;
using test::CellConfigText;
using test::CheckRecording;
using test::ChildOptions;
using test::FreePort;
using test::Handshake;
using test::InfoRun;
using test::kRecordBytes;
using test::PlayedFrames;
using test::PlcClient;
using test::RecordingCheck;
using test::RecordingInfo;
using test::WaitPortOpen;
using ::testing::HasSubstr;

constexpr std::uint16_t kFault = static_cast<std::uint16_t>(io::ResultCode::kFault);
constexpr std::uint16_t kRecordingFailed =
    static_cast<std::uint16_t>(io::ErrorCode::kRecordingFailed);

/// The disk-full run shared by the two ways of filling it: `visible(pid)` is where this process
/// reads the recording that the child `pid` writes to `record`.
void DiskFullWhileRecording(const std::string& tag, const ChildOptions& o,
                            const std::string& record,
                            const std::function<std::string(pid_t)>& visible,
                            std::uint64_t expect_complete, const char* expect_error) {
  const std::string source = test::CubeRecording(0, 20);
  ASSERT_FALSE(source.empty());
  const int port = FreePort();
  const std::string config = test::WriteTextFile(
      tag + ".toml",
      CellConfigText("replay:" + source + "?pace=fast&loop=1", "modbus", port, record));
  CellChild cell(config, tag, o);
  ASSERT_TRUE(WaitPortOpen(port, cell, 60000)) << cell.log();
  PlcClient plc(port);
  ASSERT_TRUE(plc.ok());
  // Cycle until the recording fails, then 10 more: each trigger gets its result.
  int after_fault = -1, handshakes = 0;
  while (after_fault < 10 && handshakes < 100) {
    const Handshake h = plc.Trigger(10000);
    ++handshakes;
    ASSERT_TRUE(h.ok) << "handshake " << handshakes << ": " << h.what << "\n" << cell.log();
    EXPECT_TRUE(h.one_result);
    EXPECT_NE(h.code, kFault);
    if (after_fault >= 1) {  // the results after the failed write carry the error code
      EXPECT_EQ(h.error, kRecordingFailed) << "handshake " << handshakes;
    }
    if (after_fault >= 0)
      ++after_fault;
    else if (cell.log().find("recording stopped") != std::string::npos)
      after_fault = 0;
  }
  ASSERT_EQ(after_fault, 10) << "the recording never failed after " << handshakes << " frames\n"
                             << cell.log();
  EXPECT_TRUE(cell.running());
  const std::string log = cell.log();
  EXPECT_THAT(log, HasSubstr("recording stopped"));
  EXPECT_THAT(log, HasSubstr(expect_error));

  // Readable up to its last complete frame, while the cell keeps running.
  const std::string visible_record = visible(cell.pid());
  const RecordingCheck k = CheckRecording(visible_record, source);
  ASSERT_TRUE(k.error.empty()) << k.error;
  EXPECT_EQ(k.complete, expect_complete);
  EXPECT_EQ(k.good, k.complete);
  EXPECT_EQ(k.exact, k.good) << "recorded frames differ from the replayed ones";
  EXPECT_TRUE(k.partial_tail) << "the failed record should be a cut-off tail";
  EXPECT_TRUE(k.only_tail_bad);
  EXPECT_FALSE(k.count_stale) << "the count covers every complete record";
  const InfoRun info = RecordingInfo(visible_record);
  EXPECT_EQ(info.good, static_cast<long>(k.complete)) << info.out;
  EXPECT_TRUE(info.lists_truncated) << info.out;
  int bad = 0;
  EXPECT_EQ(PlayedFrames(visible_record, &bad), static_cast<int>(k.complete));
  EXPECT_EQ(bad, 1);

  cell.Signal(SIGTERM);
  ASSERT_TRUE(cell.Wait(10000));
  EXPECT_EQ(cell.exit_code(), kExitOk) << cell.log();
}

TEST(CellFaults, DiskFullWhileRecordingOnASmallTmpfs) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  const std::string dir = test::TempDir() + "/full";
  std::filesystem::create_directories(dir);
  // A 2 MiB tmpfs in a private mount namespace of the child only (nothing is mounted here).
  const std::string probe =
      "unshare --mount --propagation private sh -c 'mount -t tmpfs -o size=1m tribors-probe " +
      dir + "' >/dev/null 2>&1";
  if (std::system(probe.c_str()) != 0)
    GTEST_SKIP() << "mounting a tmpfs in a private mount namespace is not permitted here";
  ChildOptions o;
  o.prefix = {"/usr/bin/unshare",
              "--mount",
              "--propagation",
              "private",
              "/bin/sh",
              "-c",
              "mount -t tmpfs -o size=2m tribors-full \"$0\" && exec \"$@\"",
              dir};
  // (2 MiB - 256 B header) / 307232 B per record: 6 complete records, the 7th cut off. This
  // process sees the child's tmpfs through /proc/<pid>/root.
  const std::string record = dir + "/frames.trrec";
  DiskFullWhileRecording(
      "tmpfs", o, record,
      [&](pid_t pid) { return "/proc/" + std::to_string(pid) + "/root" + record; },
      (2u * 1024 * 1024 - 256) / kRecordBytes, "No space left on device");
}

TEST(CellFaults, FileSizeLimitWhileRecording) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  // RLIMIT_FSIZE with SIGXFSZ ignored: the write that crosses the limit is cut short there, the
  // next fails with EFBIG (what a full disk does with ENOSPC). 5 records and 1000 bytes.
  ChildOptions o;
  o.fsize_limit = 256 + 5 * static_cast<long long>(kRecordBytes) + 1000;
  const std::string record = test::TempDir() + "/fsize.trrec";
  DiskFullWhileRecording(
      "fsize", o, record, [&](pid_t) { return record; }, 5, "File too large");
}

TEST(CellFaults, StartsWithoutItsRecordingWhenTheDiskIsAlreadyFull) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  // Restarted (or rebooted) onto the disk it filled: not even the 256-byte header fits. A full
  // disk is a runtime condition, not a config error: the cell runs, without recording, and says
  // so (a config error would be exit 2, which systemd does not restart).
  const std::string source = test::CubeRecording(0, 20);
  ASSERT_FALSE(source.empty());
  const int port = FreePort();
  const std::string record = test::TempDir() + "/full_at_start.trrec";
  const std::string config = test::WriteTextFile(
      "full_at_start.toml",
      CellConfigText("replay:" + source + "?pace=fast&loop=1", "modbus", port, record));
  ChildOptions o;
  o.fsize_limit = 100;
  CellChild cell(config, "full_at_start", o);
  ASSERT_TRUE(WaitPortOpen(port, cell, 60000)) << "exit " << cell.exit_code() << "\n" << cell.log();
  PlcClient plc(port);
  ASSERT_TRUE(plc.ok());
  for (int k = 0; k < 5; ++k) {
    const Handshake h = plc.Trigger(10000);
    ASSERT_TRUE(h.ok) << h.what << "\n" << cell.log();
    EXPECT_TRUE(h.one_result);
    EXPECT_NE(h.code, kFault);
    EXPECT_EQ(h.error, kRecordingFailed);
  }
  EXPECT_THAT(cell.log(), HasSubstr("recording not started"));
  EXPECT_THAT(cell.log(), HasSubstr("File too large"));
  cell.Signal(SIGTERM);
  ASSERT_TRUE(cell.Wait(10000));
  EXPECT_EQ(cell.exit_code(), kExitOk) << cell.log();
}

// [recording] features on a full disk (RLIMIT_FSIZE, EFBIG): at start the cell runs without the
// log ("features not started", not a config error); when it fills up while running, the log
// stops ("features stopped") and the log reads up to its last complete record. Every trigger gets
// its result either way, with error code 9 from then on. No time budget: every cube frame is a
// match (a record) however slow the build (ThreadSanitizer).
TEST(CellFaults, FeatureLogOnAFullDiskStopsItNotTheCell) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  const std::string source = test::CubeRecording(0, 20);
  ASSERT_FALSE(source.empty());
  for (const long long limit : {100LL, 6000LL}) {
    const int port = FreePort();
    const std::string log_path = test::TempDir() + "/features_" + std::to_string(limit) + ".trfl";
    const std::string tag = "features_full_" + std::to_string(limit);
    const std::string config = test::WriteTextFile(
        tag + ".toml",
        CellConfigText("replay:" + source + "?pace=fast&loop=1", "modbus", port, "") +
            "features = \"" + log_path + "\"\n[recognition]\ntime_budget_ms = 0\n");
    ChildOptions o;
    o.fsize_limit = limit;
    CellChild cell(config, tag, o);
    ASSERT_TRUE(WaitPortOpen(port, cell, 60000)) << "exit " << cell.exit_code() << "\n"
                                                 << cell.log();
    PlcClient plc(port);
    ASSERT_TRUE(plc.ok());
    const char* expect = limit == 100 ? "features not started" : "features stopped";
    // Until the log has failed (at once at start: 100 bytes do not hold the 128-byte header;
    // 6000 bytes hold the header and two records), then 3 more: each gets its result.
    int after_fault = -1, handshakes = 0;
    while (after_fault < 3 && handshakes < 60) {
      const Handshake h = plc.Trigger(30000);
      ++handshakes;
      ASSERT_TRUE(h.ok) << h.what << "\n" << cell.log();
      EXPECT_TRUE(h.one_result);
      EXPECT_NE(h.code, kFault);
      if (after_fault >= 1) {
        EXPECT_EQ(h.error, kRecordingFailed) << "handshake " << handshakes;
      }
      if (after_fault >= 0)
        ++after_fault;
      else if (cell.log().find(expect) != std::string::npos)
        after_fault = 0;
    }
    ASSERT_EQ(after_fault, 3) << "no '" << expect << "' after " << handshakes << " frames\n"
                              << cell.log();
    EXPECT_THAT(cell.log(), HasSubstr("File too large"));
    if (limit > 100) {  // two complete records, then the cut-off one
      std::vector<std::string> notes;
      const tools::FeatureLog log = tools::LoadFeatureLog(log_path, true, &notes);
      EXPECT_GE(log.frames.size(), 1u);
      EXPECT_FALSE(notes.empty());
    }
    cell.Signal(SIGTERM);
    ASSERT_TRUE(cell.Wait(10000));
    EXPECT_EQ(cell.exit_code(), kExitOk) << cell.log();
  }
}

}  // namespace
}  // namespace tribors::cell
