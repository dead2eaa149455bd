#pragma once
/// The state shared between the recognition loop (firmware/) and the PLC-facing drivers
/// (drivers/io: Modbus server, GPIO): a status snapshot the loop publishes and an inbox of PLC
/// commands. Neither side ever blocks the other and nothing here allocates.
///
///  * CellStatus: written only by the loop (one writer) through a SeqLock; the Modbus server and
///    the GPIO driver read consistent snapshots at any time.
///  * ControlInbox: atomics written by the Modbus server / GPIO thread (edge counters, levels) and
///    read by the loop. Edges are counted, not flagged, so none is lost between two reads.

#include <atomic>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace tribors::io {

/// Single-writer, many-reader sequence lock for a trivially copyable value. Store() never waits;
/// Load() retries while a store is in progress (a store is a memcpy of a few hundred bytes).
template <typename T>
class SeqLock {
  static_assert(std::is_trivially_copyable_v<T>, "SeqLock holds plain data");

 public:
  /// Only one thread may call Store().
  void Store(const T& value) {
    const std::uint32_t s = seq_.load(std::memory_order_relaxed);
    seq_.store(s + 1, std::memory_order_relaxed);
    CopyIn(value);  // release stores: the odd sequence is visible before any new word
    seq_.store(s + 2, std::memory_order_release);
  }
  /// Any thread. Returns the latest complete value.
  [[nodiscard]] T Load() const {
    T out;
    for (;;) {
      const std::uint32_t s0 = seq_.load(std::memory_order_acquire);
      if (s0 & 1U) continue;
      CopyOut(out);  // acquire loads: the re-read of the sequence cannot move before them
      if (seq_.load(std::memory_order_relaxed) == s0) return out;
    }
  }
  /// Number of completed stores.
  [[nodiscard]] std::uint32_t version() const { return seq_.load(std::memory_order_acquire) / 2; }

 private:
  // Word-wise atomic copies keep the race well-defined; release/acquire on the words instead of
  // fences (which ThreadSanitizer does not model).
  static constexpr std::size_t kWords = (sizeof(T) + 7) / 8;
  void CopyIn(const T& value) {
    std::uint64_t tmp[kWords] = {};
    std::memcpy(tmp, &value, sizeof(T));
    for (std::size_t i = 0; i < kWords; ++i)
      words_[i].store(tmp[i], std::memory_order_release);
  }
  void CopyOut(T& value) const {
    std::uint64_t tmp[kWords];
    for (std::size_t i = 0; i < kWords; ++i)
      tmp[i] = words_[i].load(std::memory_order_acquire);
    std::memcpy(&value, tmp, sizeof(T));
  }
  std::atomic<std::uint32_t> seq_{0};
  std::atomic<std::uint64_t> words_[kWords] = {};
};

/// Result code register values (input register kResultCode).
enum class ResultCode : std::uint16_t {
  kNone = 0,    ///< no result yet
  kMatch = 1,   ///< part found: pose valid (PASS)
  kReject = 2,  ///< no part / not verified (REJECT); reject_reason says why
  kFault = 3,   ///< the cycle failed (camera); error_code says why
};

/// Error code register values (input register kErrorCode). Stays set until cleared by the PLC
/// (clear-error bit) or, for camera faults, until the camera has recovered.
enum class ErrorCode : std::uint16_t {
  kNone = 0,
  kCameraTimeout = 1,    ///< no frame within the grab timeout
  kCameraLost = 2,       ///< the camera went away; reconnecting with backoff
  kCameraConfig = 3,     ///< the camera refused the configuration
  kBadFrame = 4,         ///< a frame could not be used (corrupt, incomplete)
  kTriggerOverrun = 5,   ///< a trigger while the cell was not READY (trigger ignored)
  kReloadFailed = 6,     ///< SIGHUP reload failed; the old config and model stay active
  kSourceEnded = 7,      ///< a finite source (replay) ended and does not loop
  kInternal = 8,         ///< reserved: faults without a code of their own (not raised)
  kRecordingFailed = 9,  ///< the frame recording stopped (disk full); results go on
  kGpioFailed = 10,      ///< the GPIO driver failed (chip gone, trigger unreadable, output write)
};

const char* ToString(ResultCode code);
const char* ToString(ErrorCode code);

/// Everything the loop publishes. Plain data, copied whole into the SeqLock.
struct CellStatus {
  // Status bits (input register kStatus).
  bool ready = false;            ///< the loop accepts a trigger now
  bool busy = false;             ///< acquisition or recognition in progress
  bool result_valid = false;     ///< a result is published and not yet acknowledged
  bool pass = false;             ///< the published result is a match
  bool reject = false;           ///< the published result is a reject
  bool error = false;            ///< error_code != kNone
  bool online = false;           ///< the loop is running with the camera open
  bool trigger_enabled = false;  ///< echo of the PLC's trigger-enable bit as the loop sees it

  std::uint32_t triggers_taken = 0;  ///< ControlInbox::modbus_triggers value the loop has taken
  std::uint32_t acquisition_id = 0;  ///< +1 per frame grabbed for a trigger (monotonic)
  std::uint32_t result_id = 0;       ///< +1 per published result (monotonic)
  ResultCode result_code = ResultCode::kNone;
  std::uint16_t reject_reason = 0;  ///< tribors::RejectReason value (0 = none)
  ErrorCode error_code = ErrorCode::kNone;
  std::uint16_t job = 0;  ///< active model (job) index
  /// Models loaded: the Modbus server accepts job select values 0 .. job_count - 1 (0: not
  /// published yet, the server's own option applies).
  std::uint16_t job_count = 0;

  // The published result. Pose of the part in the cell's frame.
  float x_mm = 0, y_mm = 0, z_mm = 0;        ///< [mm]
  float rx_deg = 0, ry_deg = 0, rz_deg = 0;  ///< [deg] R = Rz(rz) * Ry(ry) * Rx(rx)
  float score = 0;                           ///< [0, 1]
  float pose_sigma_px = 0;                   ///< [px] Result::vertex_sigma_px of a match
  float edge_contrast_grey = 0;              ///< [grey levels] Result::edge_contrast of a match
  std::uint16_t lines_matched = 0;
  std::uint16_t view_class = 0;
  std::uint16_t object = 0;
  std::uint32_t processing_us = 0;  ///< [us] grab end to result (recognition)

  std::uint32_t missed_triggers = 0;  ///< triggers ignored (not ready / overrun)
  std::uint32_t frames = 0;           ///< frames processed since start
};

/// PLC -> loop. Written by the Modbus server and the GPIO driver, read by the loop.
struct ControlInbox {
  std::atomic<std::uint32_t> modbus_triggers{0};  ///< +1 per trigger-bit rising edge
  std::atomic<std::uint32_t> gpio_triggers{0};    ///< +1 per debounced GPIO trigger edge
  std::atomic<std::uint32_t> acks{0};             ///< +1 per result-ack rising edge
  std::atomic<std::uint32_t> clear_errors{0};     ///< +1 per clear-error rising edge
  std::atomic<bool> trigger_enable{false};        ///< level of the trigger-enable bit
  std::atomic<std::uint16_t> job{0};              ///< requested model (job) index
};

struct CellState {
  SeqLock<CellStatus> status;
  ControlInbox control;
  /// Heartbeat: +1 per loop iteration (the loop also ticks it while idle, at least every 100 ms).
  std::atomic<std::uint32_t> heartbeat{0};
};

}  // namespace tribors::io
