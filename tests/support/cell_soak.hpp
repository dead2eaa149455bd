#pragma once
/// The cell soak (header-only; shared by tests/bench/cell_soak_bench and the short ctest
/// tests/firmware/cell_soak_alloc_test): the Cell in-process on a fast looping replay, triggered
/// over Modbus TCP by a PLC client that runs the full trigger handshake for every cycle, while
/// further clients poll the status registers. Measures what a years-long run would drift in:
///
///  * RSS (VmRSS and RssAnon from /proc/self/status) after warm-up and at the end;
///  * heap allocations of the whole process (every thread) during the measured cycles (the
///    binary must link tests/support/alloc_counter.cpp);
///  * Modbus requests sent by the clients / answered (the client got its reply) / counted by the
///    server (every one must be answered);
///  * trigger-to-result latency as the PLC sees it (trigger write -> RESULT VALID with the next
///    RESULT ID), p50/p90/p99 over the first and the last window of measured cycles (the drift
///    check takes p99 for windows of 500 or more, p90 for smaller ones);
///  * exactly one new result per trigger (RESULT ID + 1), never a fault.
///
/// The replay: `frames` frames (prime, so the frames a triggered cycle takes, which skip over the
/// replay's pool when a looping source is drained, still visit every frame) of which every
/// `real_every`-th is a real ViSP cube frame (full recognition, ~5-10 ms) and the others an empty
/// scene (a flat grey frame with a few grey levels: the line extractor runs over the whole image
/// and finds nothing, a `no_segments` reject in ~0.3 ms). real_every = 1 makes every frame real.
/// Nothing in the cell knows the difference; it only makes 200,000 cycles take minutes.

#include <fcntl.h>
#include <modbus.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "drivers/camera/recording.hpp"
#include "drivers/io/modbus_server.hpp"
#include "firmware/cell.hpp"
#include "tests/support/alloc_counter.hpp"
#include "tests/support/cell_fixture.hpp"
#include "tools/common/image_io.hpp"

namespace tribors::test {

struct SoakOptions {
  int cycles = 200000;              ///< measured trigger handshakes (after warm-up)
  int warmup_cycles = 1000;         ///< handshakes before the measurement starts
  int frames = 101;                 ///< frames in the looping replay (keep it prime)
  int real_every = 10;              ///< every n-th replay frame is a real cube frame (1 = all)
  int pollers = 2;                  ///< clients polling status besides the PLC doing the handshake
  int poll_period_us = 1000;        ///< [us] pause between two requests of a poller (1 kHz)
  int window = 0;                   ///< cycles in the start / end latency windows; 0 = auto
  double time_budget_ms = 25;       ///< recognition time budget (the production setting)
  int handshake_timeout_ms = 5000;  ///< [ms] a handshake step that takes longer fails the run
  bool log_results = true;          ///< one result line per cycle, as in production (to stdout)
};

/// Latency percentiles of one window [ms].
struct SoakLatency {
  double p50 = 0, p90 = 0, p99 = 0, max = 0;
  std::size_t samples = 0;
};

struct SoakReport {
  int cycles = 0;  ///< measured handshakes completed
  int warmup_cycles = 0;
  double wall_s = 0;  ///< [s] of the measured cycles
  std::uint64_t matches = 0, rejects = 0, faults = 0;
  std::uint64_t rss_warm_kib = 0, rss_end_kib = 0;    ///< VmRSS
  std::uint64_t anon_warm_kib = 0, anon_end_kib = 0;  ///< RssAnon
  std::uint64_t allocations = 0, allocated_bytes = 0;
  std::uint64_t requests_sent = 0, requests_answered = 0;  ///< all clients, warm-up included
  std::uint64_t poll_requests = 0;                         ///< of which by the pollers
  std::uint64_t server_requests = 0, server_exceptions = 0, server_dropped = 0;
  int bad_result_ids = 0;  ///< handshakes whose result was not exactly the next result id
  int window = 0;
  SoakLatency start, end;  ///< trigger -> result, first and last window of measured cycles
  SoakLatency recognition_start, recognition_end;  ///< PROCESSING TIME register, same windows
  std::string error;                               ///< set when the run could not complete
};

namespace soak {

/// VmRSS and RssAnon [KiB] of this process, read with open/read (no heap allocation).
inline bool ReadRss(std::uint64_t* rss_kib, std::uint64_t* anon_kib) {
  char buf[4096];
  const int fd = ::open("/proc/self/status", O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const ssize_t n = ::read(fd, buf, sizeof buf - 1);
  ::close(fd);
  if (n <= 0) return false;
  buf[n] = '\0';
  const auto field = [&](const char* name, std::uint64_t* out) {
    const char* p = std::strstr(buf, name);
    if (!p) return false;
    *out = std::strtoull(p + std::strlen(name), nullptr, 10);
    return true;
  };
  return field("VmRSS:", rss_kib) && field("RssAnon:", anon_kib);
}

inline SoakLatency Percentiles(std::vector<float> v) {
  SoakLatency l;
  if (v.empty()) return l;
  std::sort(v.begin(), v.end());
  const auto at = [&](double p) {
    return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
  };
  l.samples = v.size();
  l.p50 = at(0.5);
  l.p90 = at(0.9);
  l.p99 = at(0.99);
  l.max = v.back();
  return l;
}

/// The soak replay (see the file comment), written once per test process.
inline std::string SoakRecording(int frames, int real_every) {
  const std::string path =
      TempDir() + "/soak_" + std::to_string(frames) + "_" + std::to_string(real_every) + ".trrec";
  if (std::filesystem::exists(path)) return path;
  const cv::Mat f0 = tools::ReadGrey(CubeFramePath(0));
  camera::RecordingWriter w;
  camera::RecordingMetadata meta{};
  if (w.open(path, f0.cols, f0.rows, camera::PixelFormat::kGrey8, meta) != 0) return "";
  cv::Mat empty(f0.rows, f0.cols, CV_8UC1);
  for (int i = 0; i < frames; ++i) {
    cv::Mat f;
    if (i % real_every == 0) {
      f = tools::ReadGrey(CubeFramePath(i));
    } else {
      empty.setTo(cv::Scalar(60 + (i * 37) % 120));
      f = empty;
    }
    if (w.write(f.data, static_cast<std::ptrdiff_t>(f.step), static_cast<std::uint64_t>(i),
                static_cast<std::int64_t>(i) * 40000000LL) != 0)
      return "";
  }
  w.close();
  return path;
}

inline void SleepUs(int us) {
  timespec ts{us / 1000000, static_cast<long>(us % 1000000) * 1000L};
  nanosleep(&ts, nullptr);
}

/// A libmodbus client counting its requests and answers. No allocation per request.
class Client {
 public:
  explicit Client(int port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    if (ctx_ == nullptr) return;
    modbus_set_response_timeout(ctx_, 2, 0);
    if (modbus_connect(ctx_) != 0) {
      modbus_free(ctx_);
      ctx_ = nullptr;
    }
  }
  ~Client() {
    if (ctx_ == nullptr) return;
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;
  [[nodiscard]] bool ok() const { return ctx_ != nullptr; }

  bool ReadInputs(std::uint16_t* regs) {
    return Count(modbus_read_input_registers(ctx_, 0, 46, regs) == 46);
  }
  bool ReadMirror(std::uint16_t* regs) {
    return Count(modbus_read_registers(ctx_, io::reg::kHoldingMirrorBase, 46, regs) == 46);
  }
  bool WriteControl(std::uint16_t value) {
    return Count(modbus_write_register(ctx_, io::reg::kControl, value) == 1);
  }
  /// Polls inputs 0-45 until (status & mask) == want; false after `timeout_ms`.
  bool Wait(std::uint16_t mask, std::uint16_t want, std::uint16_t* regs, int timeout_ms) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < end) {
      if (ReadInputs(regs) && (regs[io::reg::kStatus] & mask) == want) return true;
      SleepUs(50);  // a PLC polling fast, leaving the cores to the cell
    }
    return false;
  }

  std::atomic<std::uint64_t> sent{0}, answered{0};

 private:
  bool Count(bool ok) {
    sent.fetch_add(1, std::memory_order_relaxed);
    if (ok) answered.fetch_add(1, std::memory_order_relaxed);
    return ok;
  }
  modbus_t* ctx_ = nullptr;
};

inline std::uint32_t U32(const std::uint16_t* regs, int at) {
  return (static_cast<std::uint32_t>(regs[at]) << 16) | regs[at + 1];
}

}  // namespace soak

/// Points stdout (the cell's result lines) at /dev/null while it lives; the lines are still
/// formatted and written, as in production.
class DiscardStdout {
 public:
  DiscardStdout() {
    std::fflush(stdout);
    saved_ = ::dup(1);
    const int null = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
    if (null >= 0) {
      ::dup2(null, 1);
      ::close(null);
    }
  }
  ~DiscardStdout() {
    std::fflush(stdout);
    if (saved_ >= 0) {
      ::dup2(saved_, 1);
      ::close(saved_);
    }
  }
  DiscardStdout(const DiscardStdout&) = delete;
  DiscardStdout& operator=(const DiscardStdout&) = delete;

 private:
  int saved_ = -1;
};

/// Runs the soak. Result lines (log_results) go to stdout: see DiscardStdout.
inline SoakReport RunSoak(const SoakOptions& o) {
  using namespace io::reg;
  SoakReport rep;
  rep.warmup_cycles = o.warmup_cycles;
  const std::string rec = soak::SoakRecording(o.frames, o.real_every);
  if (rec.empty()) {
    rep.error = "cannot write the soak recording";
    return rep;
  }
  cell::CellConfig c = CubeCellConfig("soak", "replay:" + rec + "?pace=fast&loop=1");
  c.recognition.time_budget_ms = o.time_budget_ms;
  c.modbus.max_clients = std::max(8, o.pollers + 2);
  c.log_results = o.log_results;
  cell::Cell cell(c);
  std::string error;
  if (cell.Start(&error) != cell::kExitOk) {
    rep.error = error;
    return rep;
  }
  std::atomic<bool> stop_loop{false}, stop_polls{false};
  std::thread loop([&] {
    while (!stop_loop.load(std::memory_order_relaxed))
      cell.Step();
  });

  // Pollers: inputs 0-45 and the holding mirror in turn, every poll_period_us.
  std::vector<std::unique_ptr<soak::Client>> pollers;
  for (int i = 0; i < o.pollers; ++i)
    pollers.push_back(std::make_unique<soak::Client>(cell.modbus_port()));
  std::vector<std::thread> poll_threads;
  for (auto& p : pollers) {
    if (!p->ok()) continue;
    poll_threads.emplace_back([&stop_polls, &o, client = p.get()] {
      std::uint16_t regs[46];
      bool mirror = false;
      while (!stop_polls.load(std::memory_order_relaxed)) {
        if (mirror)
          client->ReadMirror(regs);
        else
          client->ReadInputs(regs);
        mirror = !mirror;
        soak::SleepUs(o.poll_period_us);
      }
    });
  }

  soak::Client plc(cell.modbus_port());
  const int total = o.warmup_cycles + o.cycles;
  std::vector<float> latency_ms(static_cast<std::size_t>(o.cycles));
  std::vector<float> recognition_ms(static_cast<std::size_t>(o.cycles));
  std::chrono::steady_clock::time_point t_measure{};
  int done = 0;
  if (!plc.ok()) {
    rep.error = "the PLC client cannot connect";
  } else {
    std::uint16_t regs[46];
    plc.WriteControl(kCtlTriggerEnable);
    for (int k = 0; k < total; ++k) {
      if (k == o.warmup_cycles) {
        if (!soak::ReadRss(&rep.rss_warm_kib, &rep.anon_warm_kib)) rep.error = "no /proc/self";
        t_measure = std::chrono::steady_clock::now();
        StartCountingAllocations();
      }
      if (!plc.Wait(kStReady, kStReady, regs, o.handshake_timeout_ms)) {
        rep.error = "cycle " + std::to_string(k) + ": READY did not come";
        break;
      }
      const std::uint32_t before = soak::U32(regs, kResultId);
      const auto t0 = std::chrono::steady_clock::now();
      plc.WriteControl(kCtlTriggerEnable | kCtlTrigger);
      bool got = false;
      const auto end = t0 + std::chrono::milliseconds(o.handshake_timeout_ms);
      while (!got && std::chrono::steady_clock::now() < end) {
        got = plc.ReadInputs(regs) && (regs[kStatus] & kStResultValid) &&
              soak::U32(regs, kResultId) != before;
        if (!got) soak::SleepUs(50);
      }
      const auto t1 = std::chrono::steady_clock::now();
      if (!got) {
        rep.error = "cycle " + std::to_string(k) + ": no result";
        break;
      }
      if (soak::U32(regs, kResultId) != before + 1) ++rep.bad_result_ids;
      if (k >= o.warmup_cycles) {
        const auto i = static_cast<std::size_t>(k - o.warmup_cycles);
        latency_ms[i] = std::chrono::duration<float, std::milli>(t1 - t0).count();
        recognition_ms[i] = static_cast<float>(soak::U32(regs, kProcessingUs)) / 1000.0F;
        switch (regs[kResultCode]) {
          case static_cast<std::uint16_t>(io::ResultCode::kMatch):
            ++rep.matches;
            break;
          case static_cast<std::uint16_t>(io::ResultCode::kReject):
            ++rep.rejects;
            break;
          default:
            ++rep.faults;
        }
      }
      plc.WriteControl(kCtlTriggerEnable | kCtlResultAck);
      if (!plc.Wait(kStResultValid, 0, regs, o.handshake_timeout_ms)) {
        rep.error = "cycle " + std::to_string(k) + ": RESULT VALID did not clear after the ack";
        break;
      }
      plc.WriteControl(kCtlTriggerEnable);
      if (k >= o.warmup_cycles) ++done;
    }
  }
  const auto t_end = std::chrono::steady_clock::now();
  const AllocStats allocs = StopCountingAllocations();
  soak::ReadRss(&rep.rss_end_kib, &rep.anon_end_kib);
  rep.wall_s = done > 0 ? std::chrono::duration<double>(t_end - t_measure).count() : 0.0;
  rep.allocations = allocs.allocations;
  rep.allocated_bytes = allocs.bytes;
  rep.cycles = done;

  stop_polls = true;
  for (std::thread& t : poll_threads)
    t.join();
  // Every request has had its reply (or its error) by now: the clients are synchronous.
  rep.requests_sent = plc.sent.load();
  rep.requests_answered = plc.answered.load();
  for (auto& p : pollers) {
    rep.requests_sent += p->sent.load();
    rep.requests_answered += p->answered.load();
    rep.poll_requests += p->sent.load();
  }
  const io::ModbusStats ms = cell.modbus_stats();
  rep.server_requests = ms.requests;
  rep.server_exceptions = ms.exceptions;
  rep.server_dropped = ms.dropped;
  stop_loop = true;
  loop.join();
  cell.Shutdown();

  latency_ms.resize(static_cast<std::size_t>(done));
  recognition_ms.resize(static_cast<std::size_t>(done));
  rep.window = o.window > 0 ? std::min(o.window, done / 2)
                            : std::clamp(done / 10, std::min(done / 2, 100), 10000);
  if (rep.window > 0) {
    const auto w = static_cast<std::ptrdiff_t>(rep.window);
    rep.start = soak::Percentiles({latency_ms.begin(), latency_ms.begin() + w});
    rep.end = soak::Percentiles({latency_ms.end() - w, latency_ms.end()});
    rep.recognition_start = soak::Percentiles({recognition_ms.begin(), recognition_ms.begin() + w});
    rep.recognition_end = soak::Percentiles({recognition_ms.end() - w, recognition_ms.end()});
  }
  return rep;
}

/// The pass criteria, shared by the benchmark and the ctest. Latency: the end window may be
/// slower than the start window by `latency_ratio` plus `latency_slack_ms` (the machine is
/// shared; a drift that matters is a multiple, not a few percent).
struct SoakCriteria {
  std::uint64_t max_rss_growth_kib = 1024;  ///< VmRSS and RssAnon, end - after warm-up
  double latency_ratio = 2.0;
  double latency_slack_ms = 2.0;
};

/// One line per failed criterion; empty when the run passed.
inline std::vector<std::string> SoakFailures(const SoakOptions& o, const SoakReport& r,
                                             const SoakCriteria& k) {
  std::vector<std::string> f;
  const auto add = [&](const std::string& s) { f.push_back(s); };
  if (!r.error.empty()) add("run: " + r.error);
  if (r.cycles != o.cycles)
    add("cycles: " + std::to_string(r.cycles) + " of " + std::to_string(o.cycles));
  if (r.bad_result_ids != 0)
    add("result ids: " + std::to_string(r.bad_result_ids) + " triggers without exactly one result");
  if (r.faults != 0) add("faults: " + std::to_string(r.faults));
  const auto growth = [](std::uint64_t a, std::uint64_t b) { return b > a ? b - a : 0; };
  if (growth(r.rss_warm_kib, r.rss_end_kib) > k.max_rss_growth_kib)
    add("RSS grew by " + std::to_string(growth(r.rss_warm_kib, r.rss_end_kib)) + " KiB");
  if (growth(r.anon_warm_kib, r.anon_end_kib) > k.max_rss_growth_kib)
    add("RssAnon grew by " + std::to_string(growth(r.anon_warm_kib, r.anon_end_kib)) + " KiB");
  if (r.allocations != 0)
    add("allocations: " + std::to_string(r.allocations) + " (" + std::to_string(r.allocated_bytes) +
        " bytes) during the measured cycles");
  if (r.requests_answered != r.requests_sent)
    add("modbus: " + std::to_string(r.requests_sent - r.requests_answered) + " of " +
        std::to_string(r.requests_sent) + " requests unanswered");
  if (r.server_requests != r.requests_sent)
    add("modbus: the server answered " + std::to_string(r.server_requests) + " requests, the " +
        "clients sent " + std::to_string(r.requests_sent));
  if (r.server_exceptions != 0 || r.server_dropped != 0)
    add("modbus: " + std::to_string(r.server_exceptions) + " exceptions, " +
        std::to_string(r.server_dropped) + " connections dropped");
  if (r.end.p50 > k.latency_ratio * r.start.p50 + k.latency_slack_ms)
    add("latency p50 drifted: start " + std::to_string(r.start.p50) + " ms, end " +
        std::to_string(r.end.p50) + " ms");
  // The tail: p99 where a window holds 500 cycles or more (its 6th-largest); in the sanitizer
  // runs' windows of 100, p99 is the largest, one stall of the shared machine (a 214 ms cycle
  // beside a 27 ms recognition p99 failed a clang-asan run), so p90 there.
  const bool p99_tail = std::min(r.start.samples, r.end.samples) >= 500;
  const double tail_start = p99_tail ? r.start.p99 : r.start.p90;
  const double tail_end = p99_tail ? r.end.p99 : r.end.p90;
  if (tail_end > k.latency_ratio * tail_start + k.latency_slack_ms)
    add(std::string("latency ") + (p99_tail ? "p99" : "p90") + " drifted: start " +
        std::to_string(tail_start) + " ms, end " + std::to_string(tail_end) + " ms");
  return f;
}

/// The figures, as the benchmark prints them.
inline void PrintSoak(std::FILE* out, const SoakOptions& o, const SoakReport& r) {
  const auto mib = [](std::uint64_t kib) { return static_cast<double>(kib) / 1024.0; };
  std::fprintf(out, "cycles            %d measured (+%d warm-up), %.1f s, %.0f cycles/s\n",
               r.cycles, r.warmup_cycles, r.wall_s,
               r.wall_s > 0 ? static_cast<double>(r.cycles) / r.wall_s : 0.0);
  std::fprintf(out,
               "replay            %d frames, every %d-th a real cube frame; results %llu match, "
               "%llu reject, %llu fault\n",
               o.frames, o.real_every, static_cast<unsigned long long>(r.matches),
               static_cast<unsigned long long>(r.rejects),
               static_cast<unsigned long long>(r.faults));
  std::fprintf(out, "RSS               after warm-up %.2f MiB, end %.2f MiB, diff %+.3f MiB\n",
               mib(r.rss_warm_kib), mib(r.rss_end_kib),
               (static_cast<double>(r.rss_end_kib) - static_cast<double>(r.rss_warm_kib)) / 1024.0);
  std::fprintf(
      out, "RssAnon           after warm-up %.2f MiB, end %.2f MiB, diff %+.3f MiB\n",
      mib(r.anon_warm_kib), mib(r.anon_end_kib),
      (static_cast<double>(r.anon_end_kib) - static_cast<double>(r.anon_warm_kib)) / 1024.0);
  std::fprintf(out, "allocations       %llu in the measured cycles (%.4f per cycle, %llu bytes)\n",
               static_cast<unsigned long long>(r.allocations),
               r.cycles > 0 ? static_cast<double>(r.allocations) / r.cycles : 0.0,
               static_cast<unsigned long long>(r.allocated_bytes));
  std::fprintf(out,
               "modbus            %llu requests sent, %llu answered, %llu counted by the server "
               "(%llu by %d pollers at %d us), %llu exceptions, %llu dropped\n",
               static_cast<unsigned long long>(r.requests_sent),
               static_cast<unsigned long long>(r.requests_answered),
               static_cast<unsigned long long>(r.server_requests),
               static_cast<unsigned long long>(r.poll_requests), o.pollers, o.poll_period_us,
               static_cast<unsigned long long>(r.server_exceptions),
               static_cast<unsigned long long>(r.server_dropped));
  std::fprintf(out,
               "trigger->result   start p50 %6.2f p99 %6.2f ms | end p50 %6.2f p99 %6.2f ms"
               "   (windows of %d cycles)\n",
               r.start.p50, r.start.p99, r.end.p50, r.end.p99, r.window);
  std::fprintf(out, "recognition       start p50 %6.2f p99 %6.2f ms | end p50 %6.2f p99 %6.2f ms\n",
               r.recognition_start.p50, r.recognition_start.p99, r.recognition_end.p50,
               r.recognition_end.p99);
}

}  // namespace tribors::test
