// Fault injection on the cell (issue 8), each asserting what the cell does:
//  * (GVSP packet loss from Aravis' fake camera: tests/firmware/cell_packet_loss_test.cpp, apart
//    because the tests using the fake camera run one at a time.)
//  * 10 Modbus clients polling at 1 kHz plus one client sending garbage (random bytes, oversize
//    and undersize MBAP lengths, truncated frames, unknown functions, bad quantities, random
//    PDUs): every well-formed request is answered, every garbage connection is closed or
//    answered with an exception as config/modbus-registers.md says, and the loop's trigger-to-
//    result p50/p99 stay within a ratio of the no-load run in the same test.
//  * (The disk filling up while recording: tests/firmware/cell_disk_full_test.cpp.)
//  * tribors-cell killed while writing a recording: SIGKILL sent the moment the file size shows a
//    frame record half written, several times, and a process killed by SIGXFSZ inside a record
//    write: every file plays (RecordingReader, `tribors recording info`, the replay source) up to
//    its last complete frame, each of those frames bit-exact.
// Timing is never asserted absolutely: latencies are compared with a reference run in the same
// test with generous ratios, and timeouts are seconds (a loaded 2-core machine must not flake).
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <modbus.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <memory>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "drivers/camera/frame_source.hpp"
#include "drivers/camera/recording.hpp"
#include "drivers/camera/uri.hpp"
#include "drivers/io/modbus_server.hpp"
#include "firmware/cell.hpp"
#include "tests/drivers/modbus/modbus_test_support.hpp"
#include "tests/support/cell_child.hpp"
#include "tests/support/cell_fixture.hpp"
#include "tests/support/cell_handshake.hpp"
#include "tests/support/cell_soak.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/sanitizers.hpp"

namespace tribors::cell {
namespace {

using test::CellLoop;
using test::Handshake;
using test::Percentile;
using test::PlcClient;

constexpr std::uint16_t kFault = static_cast<std::uint16_t>(io::ResultCode::kFault);

// ---------------------------------------------------------------------------------------------
// Modbus load and garbage

/// A client polling inputs 0-45 / the holding mirror at `period_us` while `on`, counting
/// requests and replies.
struct Poller {
  std::atomic<std::uint64_t> sent{0}, answered{0};
  std::atomic<bool> connected{false};
  void Run(int port, int period_us, const std::atomic<bool>& on, const std::atomic<bool>& stop) {
    io::test::ModbusClient c = io::test::Connect(port);
    connected = c != nullptr;
    if (!c) return;
    modbus_set_response_timeout(c.get(), 2, 0);
    std::uint16_t regs[46];
    auto next = std::chrono::steady_clock::now();
    bool mirror = false;
    while (!stop.load()) {
      if (!on.load()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        next = std::chrono::steady_clock::now();
        continue;
      }
      const int n = mirror ? modbus_read_registers(c.get(), io::reg::kHoldingMirrorBase, 46, regs)
                           : modbus_read_input_registers(c.get(), 0, 46, regs);
      mirror = !mirror;
      ++sent;
      if (n == 46) ++answered;
      next += std::chrono::microseconds(period_us);
      const auto now = std::chrono::steady_clock::now();
      if (next < now) next = now;  // behind: no burst to catch up
      std::this_thread::sleep_until(next);
    }
  }
};

enum class Garbage {
  kRandomBytes,    // random bytes whose protocol id field is not 0 -> closed
  kOversize,       // MBAP length 255..65535 -> closed
  kUndersize,      // MBAP length 0 or 1 -> closed
  kTruncated,      // a request cut short, then the client vanishes -> no reply, others unharmed
  kCompletedLate,  // a request sent in pieces 20 ms apart -> answered normally
  kBadFunction,    // well-framed, function 0x5A -> exception 01
  kBadQuantity,    // read of 0 or 126+ registers -> exception 03
  kRandomPdu,      // well-framed, random PDU (no writes) -> a reply or an exception, not a close
  kCount,
};
const char* Name(Garbage g) {
  static const char* kNames[] = {"random bytes", "oversize length", "undersize length",
                                 "truncated",    "completed late",  "bad function",
                                 "bad quantity", "random pdu"};
  return kNames[static_cast<int>(g)];
}

struct GarbageStats {
  int sent[static_cast<int>(Garbage::kCount)] = {};
  int as_expected[static_cast<int>(Garbage::kCount)] = {};
  std::vector<std::string> unexpected;
};

/// A reply to transaction `tid`: the whole ADU as the MBAP length says, or empty.
std::vector<std::uint8_t> ReadReply(const io::test::RawSocket& s, int timeout_ms) {
  std::vector<std::uint8_t> head = s.Receive(7, timeout_ms);
  if (head.size() < 7) return {};
  const std::size_t length = (static_cast<std::size_t>(head[4]) << 8) | head[5];
  std::vector<std::uint8_t> rest = s.Receive(length - 1, timeout_ms);
  head.insert(head.end(), rest.begin(), rest.end());
  return head;
}

/// One garbage exchange on a fresh connection. Returns whether the server did what the register
/// map says it does for this kind of input.
bool SendGarbage(int port, Garbage g, std::mt19937& rng, std::string* what) {
  using io::test::Adu;
  using io::test::Pdu;
  io::test::RawSocket s(port);
  if (s.fd() < 0) {
    *what = "connect failed";
    return false;
  }
  const auto byte = [&] { return static_cast<std::uint8_t>(rng() & 0xFF); };
  const auto tid = static_cast<std::uint16_t>(rng() & 0xFFFF);
  constexpr int kWaitMs = 3000;
  switch (g) {
    case Garbage::kRandomBytes: {
      std::vector<std::uint8_t> b(7 + rng() % 250);
      for (auto& x : b)
        x = byte();
      if (b[2] == 0 && b[3] == 0) b[3] = 1;  // protocol id != 0
      s.Send(b);
      if (!s.WaitClosed(kWaitMs)) return *what = "not closed", false;
      return true;
    }
    case Garbage::kOversize: {
      std::vector<std::uint8_t> b = Adu(tid, 255, Pdu(4, 0, 46));
      const auto length = static_cast<std::uint16_t>(255 + rng() % (65536 - 255));
      b[4] = static_cast<std::uint8_t>(length >> 8);
      b[5] = static_cast<std::uint8_t>(length & 0xFF);
      for (int i = 0; i < 100; ++i)
        b.push_back(byte());
      s.Send(b);
      if (!s.WaitClosed(kWaitMs)) return *what = "not closed", false;
      return true;
    }
    case Garbage::kUndersize: {
      std::vector<std::uint8_t> b = Adu(tid, 255, Pdu(4, 0, 46));
      b[4] = 0;
      b[5] = static_cast<std::uint8_t>(rng() % 2);
      s.Send(b);
      if (!s.WaitClosed(kWaitMs)) return *what = "not closed", false;
      return true;
    }
    case Garbage::kTruncated: {
      std::vector<std::uint8_t> b = Adu(tid, 255, Pdu(4, 0, 46));
      b.resize(1 + rng() % (b.size() - 1));
      s.Send(b);
      // Nothing comes back for half a request; then the client goes away mid-request.
      if (!s.Receive(1, 50).empty()) return *what = "a reply to half a request", false;
      return true;
    }
    case Garbage::kCompletedLate: {
      const std::vector<std::uint8_t> b = Adu(tid, 255, Pdu(4, 0, 46));
      const std::size_t cut = 1 + rng() % (b.size() - 1);
      s.Send({b.begin(), b.begin() + static_cast<std::ptrdiff_t>(cut)});
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      s.Send({b.begin() + static_cast<std::ptrdiff_t>(cut), b.end()});
      const std::vector<std::uint8_t> r = ReadReply(s, kWaitMs);
      if (r.size() != 9 + 92 || r[7] != 4) return *what = "no normal reply", false;
      return true;
    }
    case Garbage::kBadFunction:
    case Garbage::kBadQuantity: {
      const bool function = g == Garbage::kBadFunction;
      const std::uint16_t quantity = rng() % 2 ? 0 : static_cast<std::uint16_t>(126 + rng() % 900);
      s.Send(Adu(tid, 255, function ? Pdu(0x5A, 0, 1) : Pdu(4, 0, quantity)));
      const std::vector<std::uint8_t> r = ReadReply(s, kWaitMs);
      const std::uint8_t fc = function ? 0x5A : 4, code = function ? 1 : 3;
      if (r.size() != 9 || r[7] != (fc | 0x80) || r[8] != code)
        return *what = "no exception " + std::to_string(code), false;
      if (r[0] != tid >> 8 || r[1] != (tid & 0xFF)) return *what = "wrong transaction id", false;
      return true;
    }
    case Garbage::kRandomPdu: {
      std::vector<std::uint8_t> pdu(1 + rng() % 252);
      for (auto& x : pdu)
        x = byte();
      // No writes: the PLC's handshake owns the control register.
      if (pdu[0] == 6 || pdu[0] == 16 || pdu[0] == 23 || pdu[0] == 5 || pdu[0] == 15) pdu[0] = 0x41;
      s.Send(Adu(tid, 255, pdu));
      const std::vector<std::uint8_t> r = ReadReply(s, kWaitMs);
      if (r.size() < 9) return *what = "no reply to function " + std::to_string(pdu[0]), false;
      if ((r[7] | 0x80) != (pdu[0] | 0x80)) return *what = "reply to another function", false;
      return true;
    }
    case Garbage::kCount:
      break;
  }
  return false;
}

/// Handshakes until `n` results; the cell's trigger->result times [ms] of the recognized ones.
std::vector<double> RunHandshakes(PlcClient& plc, CellLoop& loop, int n, int* bad) {
  loop.TakeLatencies();
  for (int k = 0; k < n; ++k) {
    const Handshake h = plc.Trigger(10000);
    if (!h.ok || !h.one_result || h.code == kFault) ++*bad;
    if (!h.ok) break;
  }
  return loop.TakeLatencies();
}

TEST(CellFaults, TenPollersAtOneKilohertzAndAGarbageClientKeepTheLoopLatency) {
  const std::string rec = test::CubeRecording(0, 40);
  ASSERT_FALSE(rec.empty());
  CellConfig c = test::CubeCellConfig("load.toml", "replay:" + rec + "?pace=fast&loop=1");
  c.modbus.max_clients = 32;
  c.modbus.idle_timeout_ms = 0;
  Cell cell(c);
  std::string error;
  ASSERT_EQ(cell.Start(&error), kExitOk) << error;
  CellLoop loop(cell);
  PlcClient plc(cell.modbus_port());
  ASSERT_TRUE(plc.ok());
  int bad = 0;
  RunHandshakes(plc, loop, 20, &bad);  // warm-up
  ASSERT_EQ(bad, 0);

  // 10 pollers at 1 kHz and the garbage client, switched on and off: rounds of handshakes
  // without and with the load alternate, so a change in the machine's other load hits both.
  const std::uint64_t answered_before = cell.modbus_stats().requests;
  std::atomic<bool> stop{false}, on{false};
  constexpr int kPollers = 10;
  std::vector<std::unique_ptr<Poller>> pollers;
  std::vector<std::thread> threads;
  for (int i = 0; i < kPollers; ++i) {
    pollers.push_back(std::make_unique<Poller>());
    threads.emplace_back([&stop, &on, p = pollers.back().get(), port = cell.modbus_port()] {
      p->Run(port, 1000, on, stop);
    });
  }
  GarbageStats garbage;
  threads.emplace_back([&] {
    std::mt19937 rng(8);  // seeded: the same garbage every run
    for (int i = 0; !stop.load();) {
      if (!on.load()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        continue;
      }
      const auto g = static_cast<Garbage>(i++ % static_cast<int>(Garbage::kCount));
      std::string what;
      ++garbage.sent[static_cast<int>(g)];
      if (SendGarbage(cell.modbus_port(), g, rng, &what))
        ++garbage.as_expected[static_cast<int>(g)];
      else
        garbage.unexpected.push_back(std::string(Name(g)) + ": " + what);
    }
  });
  constexpr int kRounds = 4, kPerRound = 40;
  std::vector<double> quiet, loaded;
  double loaded_s = 0;
  for (int round = 0; round < kRounds; ++round) {
    const std::vector<double> q = RunHandshakes(plc, loop, kPerRound, &bad);
    quiet.insert(quiet.end(), q.begin(), q.end());
    on = true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // every client polling
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<double> l = RunHandshakes(plc, loop, kPerRound, &bad);
    loaded_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    on = false;
    loaded.insert(loaded.end(), l.begin(), l.end());
  }
  stop = true;
  for (std::thread& t : threads)
    t.join();

  EXPECT_EQ(bad, 0) << "handshakes without exactly one result under load";
  std::uint64_t sent = 0, answered = 0;
  for (const auto& p : pollers) {
    EXPECT_TRUE(p->connected);
    sent += p->sent;
    answered += p->answered;
  }
  EXPECT_EQ(answered, sent) << "well-formed requests unanswered";
  EXPECT_GT(sent, static_cast<std::uint64_t>(kPollers) * 100);
  EXPECT_GE(cell.modbus_stats().requests - answered_before, sent);
  int garbage_total = 0;
  for (int g = 0; g < static_cast<int>(Garbage::kCount); ++g) {
    EXPECT_GE(garbage.sent[g], 1) << Name(static_cast<Garbage>(g));
    EXPECT_EQ(garbage.as_expected[g], garbage.sent[g]) << Name(static_cast<Garbage>(g));
    garbage_total += garbage.sent[g];
  }
  for (const std::string& u : garbage.unexpected)
    ADD_FAILURE() << "garbage: " << u;
  EXPECT_GT(cell.modbus_stats().malformed, 0u);
  // The cell is still the PLC's: one more handshake.
  EXPECT_TRUE(plc.Trigger(10000).ok);

  const double q50 = Percentile(quiet, 0.5), q99 = Percentile(quiet, 0.99);
  const double l50 = Percentile(loaded, 0.5), l99 = Percentile(loaded, 0.99);
  std::printf(
      "no load: trigger->result p50 %.2f ms p99 %.2f ms | 10 pollers (%.0f requests/s) + "
      "garbage (%d connections): p50 %.2f ms p99 %.2f ms (ratios %.2f, %.2f)\n",
      q50, q99, static_cast<double>(sent) / loaded_s, garbage_total, l50, l99, l50 / q50,
      l99 / q99);
  EXPECT_EQ(quiet.size(), static_cast<std::size_t>(kRounds * kPerRound));
  EXPECT_EQ(loaded.size(), static_cast<std::size_t>(kRounds * kPerRound));
  // Generous: on two cores the 10,000 requests/s take CPU from the loop (normal scheduling
  // here; a cell pins the loop with SCHED_FIFO). A loop blocked by the server, or the server by
  // a client, would be far beyond this or time out.
  EXPECT_LE(l50, 4.0 * q50 + 5.0);
  EXPECT_LE(l99, 4.0 * q99 + 10.0);
}

// ---------------------------------------------------------------------------------------------
// tribors-cell killed while writing a recording (tests/support/cell_child.hpp)

using test::CellChild;
using test::CellConfigText;
using test::CheckRecording;
using test::ChildOptions;
using test::InfoRun;
using test::kRecordBytes;
using test::PlayedFrames;
using test::RecordingCheck;
using test::RecordingInfo;

/// Waits until process `pid` has a handler for `sig` (the SigCgt mask of /proc/PID/status).
bool WaitUntilSignalCaught(pid_t pid, int sig, int timeout_ms) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  const std::string path = "/proc/" + std::to_string(pid) + "/status";
  while (std::chrono::steady_clock::now() < end) {
    std::ifstream status(path);
    for (std::string line; std::getline(status, line);) {
      if (line.rfind("SigCgt:", 0) != 0) continue;
      const unsigned long long mask = std::stoull(line.substr(7), nullptr, 16);
      if ((mask >> (sig - 1)) & 1ull) return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

// SIGTERM while Start() opens a GigE camera that does not answer (a TEST-NET address: Aravis
// waits 5 x 500 ms for its GVCP reply; it exited 2.6 s after the signal): the start guard ends
// the process 1 s after the signal. Where the network refuses the address at once, the start
// fails over to the reconnect thread and the ordinary stop is timed instead.
TEST(CellFaults, SigtermWhileTheCameraOpensStopsWithinASecondAndAHalf) {
  const std::string config = test::WriteTextFile(
      "gige_start.toml", CellConfigText("gige:192.0.2.1", "modbus", test::FreePort(), ""));
  CellChild cell(config, "gige_start");
  // Once SIGTERM has its handler (installed right before Start()), the cell is in Start(): opening
  // the camera. A fixed wait was too short under ThreadSanitizer on a loaded machine (the signal
  // then ended the process by its default action).
  ASSERT_TRUE(WaitUntilSignalCaught(cell.pid(), SIGTERM, 30000)) << cell.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(cell.running()) << cell.log();
  const auto t0 = std::chrono::steady_clock::now();
  cell.Signal(SIGTERM);
  ASSERT_TRUE(cell.Wait(10000)) << cell.log();
  const double stop_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const bool guard = cell.log().find("did not end within 1 s of the signal") != std::string::npos;
  std::printf("stopped %.0f ms after SIGTERM (%s)\n", stop_ms,
              guard ? "the start guard ended it" : "the start had returned");
  EXPECT_EQ(cell.exit_code(), kExitOk) << cell.log();
#if defined(TRIBORS_UNDER_TSAN)
  // Under ThreadSanitizer the stop took 2.0 s (its deferred signal handling and slow exit): the
  // bound only checks that it ends; the release and ASan runs check the 1 s guard.
  constexpr double kLimitMs = 3500.0;
#else
  constexpr double kLimitMs = 1500.0;
#endif
  EXPECT_LT(stop_ms, kLimitMs) << cell.log();
}

TEST(CellFaults, KilledWhileWritingARecordingPlaysToItsLastCompleteFrame) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  // Mostly empty-scene frames: ~1 ms cycles, so a good share of the time is the record write.
  const std::string source = test::soak::SoakRecording(101, 10);
  ASSERT_FALSE(source.empty());
  constexpr int kKills = 8;
  int mid_record = 0, stale = 0;
  for (int attempt = 0; attempt < kKills; ++attempt) {
    SCOPED_TRACE("kill " + std::to_string(attempt));
    const std::string record = test::TempDir() + "/killed_" + std::to_string(attempt) + ".trrec";
    const std::string config = test::WriteTextFile(
        "killed.toml",
        CellConfigText("replay:" + source + "?pace=fast&loop=1", "free_run", 0, record));
    CellChild cell(config, "killed_" + std::to_string(attempt));
    // SIGKILL the moment the file's size shows a record half written, after a few frames.
    int fd = -1;
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    bool killed = false;
    while (!killed && std::chrono::steady_clock::now() < end && cell.running()) {
      if (fd < 0) fd = ::open(record.c_str(), O_RDONLY | O_CLOEXEC);
      struct stat st {};
      if (fd < 0 || fstat(fd, &st) != 0) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        continue;
      }
      const auto body = static_cast<std::uint64_t>(std::max<off_t>(st.st_size - 256, 0));
      if (body >= (3 + attempt) * kRecordBytes && body % kRecordBytes != 0) {
        cell.Signal(SIGKILL);
        killed = true;
      }
    }
    if (fd >= 0) ::close(fd);
    ASSERT_TRUE(killed) << "no record write seen within 60 s\n" << cell.log();
    ASSERT_TRUE(cell.Wait(10000));
    EXPECT_EQ(cell.term_signal(), SIGKILL);

    const RecordingCheck k = CheckRecording(record, source);
    ASSERT_TRUE(k.error.empty()) << k.error;
    EXPECT_GE(k.complete, 3u + static_cast<unsigned>(attempt));
    EXPECT_EQ(k.good, k.complete);
    EXPECT_EQ(k.exact, k.good) << "recorded frames differ from the replayed ones";
    EXPECT_TRUE(k.only_tail_bad);
    mid_record += k.partial_tail ? 1 : 0;
    stale += k.count_stale ? 1 : 0;
    const InfoRun info = RecordingInfo(record);
    EXPECT_EQ(info.good, static_cast<long>(k.complete)) << info.out;
    EXPECT_EQ(info.lists_truncated, k.partial_tail) << info.out;
    EXPECT_EQ(info.exit_code, k.partial_tail ? 1 : 0) << info.out;  // 1: it lists a bad frame
    int bad = 0;
    EXPECT_EQ(PlayedFrames(record, &bad), static_cast<int>(k.complete));
    EXPECT_EQ(bad, k.partial_tail ? 1 : 0);
    std::remove(record.c_str());
  }
  std::printf("%d SIGKILLs: %d left a cut-off record, %d a stale frame count, %d a clean file\n",
              kKills, mid_record, stale, kKills - mid_record - stale);
  EXPECT_GE(mid_record, 1) << "no SIGKILL landed inside a record write";
}

TEST(CellFaults, KilledBySigxfszInsideARecordWritePlaysToItsLastCompleteFrame) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  // RLIMIT_FSIZE with SIGXFSZ's default action: the record write that reaches the limit is cut
  // there and the process dies by the signal inside that write (deterministically mid-record).
  const std::string source = test::CubeRecording(0, 20);
  ASSERT_FALSE(source.empty());
  const std::string record = test::TempDir() + "/sigxfsz.trrec";
  const std::string config = test::WriteTextFile(
      "sigxfsz.toml",
      CellConfigText("replay:" + source + "?pace=fast&loop=1", "free_run", 0, record));
  ChildOptions o;
  o.fsize_limit = 256 + 4 * static_cast<long long>(kRecordBytes) + 4096;
  o.ignore_sigxfsz = false;
  CellChild cell(config, "sigxfsz", o);
  ASSERT_TRUE(cell.Wait(60000)) << cell.log();
  EXPECT_EQ(cell.term_signal(), SIGXFSZ) << cell.log();
  const RecordingCheck k = CheckRecording(record, source);
  ASSERT_TRUE(k.error.empty()) << k.error;
  EXPECT_EQ(k.complete, 4u);
  EXPECT_EQ(k.good, 4u);
  EXPECT_EQ(k.exact, 4u);
  EXPECT_TRUE(k.partial_tail);
  EXPECT_TRUE(k.only_tail_bad);
  const InfoRun info = RecordingInfo(record);
  EXPECT_EQ(info.good, 4) << info.out;
  EXPECT_TRUE(info.lists_truncated) << info.out;
  int bad = 0;
  EXPECT_EQ(PlayedFrames(record, &bad), 4);
  EXPECT_EQ(bad, 1);
}

}  // namespace
}  // namespace tribors::cell
