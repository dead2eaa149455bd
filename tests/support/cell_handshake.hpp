#pragma once
/// Pieces of the cell fault tests (header-only): the loop on a thread that publishes what the test
/// thread may look at (Cell::counters() is loop-thread only), and a PLC running the Modbus trigger
/// handshake one trigger at a time, checking that every trigger ends in exactly one result.

#include <modbus.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "drivers/io/modbus_server.hpp"
#include "firmware/cell.hpp"

namespace tribors::test {

/// Cell::Step() on a thread until Stop(). After each step it publishes the counters and, for
/// every new recognized frame, the cell's own trigger-to-result time.
class CellLoop {
 public:
  explicit CellLoop(cell::Cell& cell) : cell_(cell) {
    latencies_ms_.reserve(1 << 16);
    thread_ = std::thread([this] { Run(); });
  }
  ~CellLoop() { Stop(); }
  CellLoop(const CellLoop&) = delete;
  CellLoop& operator=(const CellLoop&) = delete;

  void Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  [[nodiscard]] std::uint64_t cycles() const { return cycles_.load(); }
  [[nodiscard]] std::uint64_t reconnects() const { return reconnects_.load(); }
  [[nodiscard]] std::uint64_t last_frame_id() const { return last_frame_id_.load(); }
  /// [ms] the longest single Step() since the last call (the loop's stall: heartbeat and
  /// watchdog are ticked between steps).
  double TakeLongestStepMs() { return static_cast<double>(longest_step_us_.exchange(0)) * 1e-3; }
  /// [ms] trigger -> result of the frames recognized since the last call.
  std::vector<double> TakeLatencies() {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<double> out;
    out.swap(latencies_ms_);
    latencies_ms_.reserve(1 << 16);
    return out;
  }

 private:
  void Run() {
    std::uint64_t seen = 0;
    while (!stop_) {
      const auto t0 = std::chrono::steady_clock::now();
      cell_.Step();
      const auto us = std::chrono::duration_cast<std::chrono::microseconds>(
                          std::chrono::steady_clock::now() - t0)
                          .count();
      if (us > longest_step_us_.load()) longest_step_us_ = us;
      const cell::CellCounters& c = cell_.counters();
      if (c.cycles != seen) {
        seen = c.cycles;
        std::lock_guard<std::mutex> lock(mutex_);
        latencies_ms_.push_back(static_cast<double>(c.last_trigger_to_result_ns) * 1e-6);
      }
      last_frame_id_ = c.last_frame_id;
      reconnects_ = c.reconnects;
      cycles_ = c.cycles;
    }
  }
  cell::Cell& cell_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> cycles_{0}, reconnects_{0}, last_frame_id_{0};
  std::atomic<std::int64_t> longest_step_us_{0};
  std::mutex mutex_;
  std::vector<double> latencies_ms_;
  std::thread thread_;
};

/// One trigger handshake's outcome.
struct Handshake {
  bool ok = false;          ///< READY came, a result came, the ack was taken
  bool one_result = false;  ///< the result id advanced by exactly one
  std::uint16_t code = 0;   ///< io::ResultCode
  std::uint16_t error = 0;  ///< io::ErrorCode with the result
  std::uint32_t result_id = 0;
  std::uint32_t processing_us = 0;  ///< [us] PROCESSING TIME: grab end to result (recognition)
  std::string what;                 ///< what failed
};

/// The PLC side over libmodbus (2 s response timeout).
class PlcClient {
 public:
  explicit PlcClient(int port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    if (ctx_ == nullptr) return;
    modbus_set_response_timeout(ctx_, 2, 0);
    ok_ = modbus_connect(ctx_) == 0;
  }
  ~PlcClient() {
    if (ctx_ == nullptr) return;
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  PlcClient(const PlcClient&) = delete;
  PlcClient& operator=(const PlcClient&) = delete;
  [[nodiscard]] bool ok() const { return ok_; }

  bool Control(std::uint16_t value) {
    return modbus_write_register(ctx_, io::reg::kControl, value) == 1;
  }
  bool Read(std::uint16_t* regs) { return modbus_read_input_registers(ctx_, 0, 46, regs) == 46; }
  static std::uint32_t U32(const std::uint16_t* regs, int at) {
    return (static_cast<std::uint32_t>(regs[at]) << 16) | regs[at + 1];
  }
  /// Polls every millisecond until (status & mask) == want or `timeout_ms` passes.
  bool WaitStatus(std::uint16_t mask, std::uint16_t want, std::uint16_t* regs, int timeout_ms) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < end) {
      if (Read(regs) && (regs[io::reg::kStatus] & mask) == want) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  }
  /// Trigger enable on, wait READY, trigger edge, wait RESULT VALID with a new result id, ack,
  /// wait RESULT VALID off, trigger/ack bits back to 0. `timeout_ms` per step.
  Handshake Trigger(int timeout_ms) {
    using namespace io::reg;
    Handshake h;
    std::uint16_t regs[46];
    if (!Control(kCtlTriggerEnable)) return Fail(h, "enable write");
    if (!WaitStatus(kStReady, kStReady, regs, timeout_ms)) return Fail(h, "READY did not come");
    const std::uint32_t before = U32(regs, kResultId);
    if (!Control(kCtlTriggerEnable | kCtlTrigger)) return Fail(h, "trigger write");
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    bool got = false;
    while (!got && std::chrono::steady_clock::now() < end) {
      got = Read(regs) && (regs[kStatus] & kStResultValid) && U32(regs, kResultId) != before;
      if (!got) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    if (!got) return Fail(h, "no result");
    h.result_id = U32(regs, kResultId);
    h.one_result = h.result_id == before + 1;
    h.code = regs[kResultCode];
    h.error = regs[kErrorCode];
    h.processing_us = U32(regs, kProcessingUs);
    if (!Control(kCtlTriggerEnable | kCtlResultAck)) return Fail(h, "ack write");
    if (!WaitStatus(kStResultValid, 0, regs, timeout_ms)) return Fail(h, "RESULT VALID stayed");
    if (!Control(kCtlTriggerEnable)) return Fail(h, "enable write");
    h.ok = true;
    return h;
  }

 private:
  static Handshake Fail(Handshake h, const char* what) {
    h.what = what;
    return h;
  }
  modbus_t* ctx_ = nullptr;
  bool ok_ = false;
};

/// p in [0, 1] of `v` (0 when empty).
inline double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

}  // namespace tribors::test
