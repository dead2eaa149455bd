#pragma once
/// FrameSource: the one interface every camera backend implements (replay, image sequences, V4L2,
/// GigE Vision). A small state machine in the libcamera/PX4 manner:
///
///     Closed --open()--> Open --configure()--> Configured --start()--> Running
///        ^                                         ^                     | grab() ...
///        +------------- close() from any state     +------ stop() -------+
///     Running --(device lost, fatal error)--> Error: close() and open() again to recover.
///     Running --(end of a finite source)----> Ended: stop(), or configure()/start() again.
///
/// Every call returns 0 or a negative errno-style code and, on failure, leaves a one-line reason
/// (reason()). Nothing throws. Buffers are allocated in start() (a fixed pool); grab() writes into
/// a caller-owned FrameSlot and does not allocate on the heap.

#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "drivers/camera/frame.hpp"

namespace tribors::camera {

enum class TriggerMode : std::uint32_t {
  kFreeRun = 0,   ///< the camera streams at its frame rate
  kSoftware = 1,  ///< one frame per FrameSource::trigger()
  kHardware = 2,  ///< one frame per edge on StreamConfig::trigger_line
};
const char* TriggerModeName(TriggerMode mode);

/// What the caller asks for. configure() validates it, adjusts what the device cannot do (each
/// adjustment is reported as one line) and writes the values in effect back.
struct StreamConfig {
  int width = 0;                                   ///< [px] 0: the device's current/native width
  int height = 0;                                  ///< [px] 0: the device's current/native height
  PixelFormat pixel_format = PixelFormat::kGrey8;  ///< delivered format
  double frame_rate_hz = 0.0;                      ///< [Hz] 0: the device's default
  double exposure_us = -1.0;                       ///< [us] < 0: leave the device's setting
  double gain_db = -1.0;                           ///< [dB] < 0: leave the device's setting
  TriggerMode trigger = TriggerMode::kFreeRun;
  int trigger_line = 0;  ///< hardware trigger input (Line0, Line1, ...)
  int buffer_count = 4;  ///< [buffers] in the pool allocated by start(), 2..64

  /// Checks ranges that do not depend on a device (Ceres style). False with a reason when invalid.
  bool IsValid(std::string* error) const;
};

enum class SourceState { kClosed, kOpen, kConfigured, kRunning, kEnded, kError };
const char* SourceStateName(SourceState state);

/// Counters since open().
struct SourceStats {
  std::uint64_t delivered = 0;   ///< [frames] handed to the caller
  std::uint64_t dropped = 0;     ///< [frames] incomplete/late frames the source discarded
  std::uint64_t bad = 0;         ///< [frames] frame-level errors returned by grab() (-EBADMSG)
  std::uint64_t timeouts = 0;    ///< grab() calls that returned -ETIMEDOUT
  std::uint64_t reconnects = 0;  ///< successful reconnections after a device loss
};

/// What the source knows about the device (filled by open()).
struct SourceInfo {
  std::string kind;       ///< "replay", "images", "v4l2", "gige"
  std::string uri;        ///< as given to the factory
  std::string model;      ///< camera model / driver card name, if known
  std::string serial;     ///< serial number / bus info, if known
  int native_width = 0;   ///< [px]
  int native_height = 0;  ///< [px]
  bool finite = false;    ///< true for sources that end (recordings, image sequences)
};

// Return codes of grab() besides 0 (also used by other calls):
//   -ETIMEDOUT  no frame within the timeout; nothing changed
//   -ENODATA    a finite source reached its end (state Ended)
//   -EBADMSG    one bad frame (corrupt recording frame, unreadable image) was skipped; reason()
//               names it; grabbing may continue
//   -ENOSPC     the slot's capacity is smaller than the configured frame
//   -EPIPE      not running (start() first)
//   -ENODEV     the device went away (state Error; close() + open() to recover)
//   other       a fatal error (state Error)
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  FrameSource(const FrameSource&) = delete;
  FrameSource& operator=(const FrameSource&) = delete;

  /// Finds and opens the device or file. Closed -> Open.
  virtual int open() = 0;
  /// Validates `config` against the device and applies it; `config` is rewritten with the values
  /// in effect and every change is appended to `adjustments` (may be null) as one line.
  /// Open/Configured/Ended -> Configured.
  virtual int configure(StreamConfig& config, std::vector<std::string>* adjustments) = 0;
  /// Allocates the buffer pool and starts streaming. Configured -> Running.
  virtual int start() = 0;
  /// Waits up to `timeout_ms` for the next frame and writes it into `slot` (see codes above).
  virtual int grab(FrameSlot& slot, int timeout_ms) = 0;
  /// Software trigger (TriggerMode::kSoftware). -ENOTSUP where there is none.
  virtual int trigger() { return -ENOTSUP; }
  /// Stops streaming and frees the pool. Running/Ended -> Configured. Idempotent.
  virtual int stop() = 0;
  /// Releases the device. Any state -> Closed. Idempotent.
  virtual void close() = 0;

  /// [bytes] a slot needs for the configured stream (valid after configure()).
  [[nodiscard]] std::size_t frame_bytes() const {
    return static_cast<std::size_t>(config_.width) * static_cast<std::size_t>(config_.height) *
           static_cast<std::size_t>(BytesPerPixel(config_.pixel_format));
  }
  [[nodiscard]] const StreamConfig& config() const { return config_; }
  [[nodiscard]] SourceState state() const { return state_; }
  /// The last failure, one line ("" when none). Stable until the next failing call.
  [[nodiscard]] const char* reason() const { return reason_; }
  [[nodiscard]] const SourceStats& stats() const { return stats_; }
  [[nodiscard]] const SourceInfo& info() const { return info_; }

 protected:
  FrameSource() { reason_[0] = '\0'; }
  /// Records a failure (printf-style, truncated to the fixed buffer; does not allocate) and
  /// returns `code` (negative).
  int Fail(int code, const char* format, ...) __attribute__((format(printf, 3, 4)));
  /// Fail() and enter the Error state.
  int Fatal(int code, const char* format, ...) __attribute__((format(printf, 3, 4)));
  /// Writes the slot geometry for the configured stream; false when the slot is too small.
  bool PrepareSlot(FrameSlot& slot) const;
  /// Shared checks of configure(): state and IsValid(). 0 or a failure code.
  int BeginConfigure(const StreamConfig& config);

  StreamConfig config_;
  SourceState state_ = SourceState::kClosed;
  SourceStats stats_;
  SourceInfo info_;
  char reason_[256];
};

/// A number for messages: "%g" (100, 0.5, 2.5e+06).
std::string FormatValue(double value);

/// Appends "field: asked A, using B" to `adjustments` when non-null.
void ReportAdjustment(std::vector<std::string>* adjustments, const char* field,
                      const std::string& asked, const std::string& used);

}  // namespace tribors::camera
