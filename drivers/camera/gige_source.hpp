#pragma once
/// GigeSource: a GigE Vision camera through Aravis (`gige:<serial | IP | device id>`).
///
/// open(): arv_camera_new() by Aravis device id, serial number or IP address (Aravis matches
/// all three). configure(): pixel format (Mono8 preferred; else Mono16, Mono12, Mono10
/// unpacked, scaled to 8 bits unless Grey16 is asked), region (clamped to the bounds and
/// reported), frame rate, exposure [us] and gain [dB] (clamped and reported), trigger mode
/// (free run; software: FrameSource::trigger() fires; hardware: LineN rising edge), GigE packet
/// size (given, or negotiated with the camera when 0). start(): creates the stream with the
/// resend policy, allocates `buffer_count` payload buffers once (one contiguous block) and pushes
/// them to the stream, starts acquisition. grab(): pops a buffer with the timeout; buffers that
/// are not complete (missing packets, timeouts, aborted) are pushed back, counted in
/// stats().dropped and never handed out. A complete buffer that is not the configured frame
/// (another size or pixel format, no image in its payload, less data than its rows need, or more
/// than a buffer holds) is pushed back and returned as -EBADMSG with what came and what was
/// expected (stats().bad; gige_frame.hpp): every later one would be the same, and waiting for a
/// frame that never comes would look like a silent camera. Chunk data after the image
/// (ChunkModeActive) and row padding are allowed. A good one is converted into the slot and
/// pushed back.
///
/// Software trigger: trigger() queues the command for a thread of the source and returns at once
/// (a GVCP write to a camera that stopped answering waits 5 x 500 ms in Aravis); a send that
/// failed is reported by the next trigger() (-EIO), a trigger while the previous one is still
/// unanswered is refused (-EBUSY), and none is sent once the control channel is lost (-ENODEV).
///
/// Device loss: Aravis' `control-lost` signal (heartbeat failed) puts the source in the Error
/// state (grab() returns -ENODEV with the reason). The next grab() calls reconnect by
/// themselves: at most one attempt per backoff period (reconnect_initial_ms, doubling up to
/// reconnect_max_ms), each re-opening the camera by the same id and re-applying the last
/// configuration; on success the state is Running again and stats().reconnects counts it.
/// Timestamps: the camera's timestamp [ns] (camera clock); frame_id: the GVSP block id.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "drivers/camera/frame_source.hpp"

namespace tribors::camera {

enum class GigeFormat { kAuto, kMono8, kMono10, kMono12, kMono16 };

struct GigeOptions {
  GigeFormat camera_format = GigeFormat::kAuto;  ///< kAuto: Mono8, else the deepest Mono offered
  int packet_size = 0;             ///< [bytes] GVSP packet size; 0: negotiate (largest that passes)
  bool packet_resend = true;       ///< ask the camera to resend missing packets
  int packet_timeout_ms = 20;      ///< [ms] before a missing packet is requested again
  int frame_retention_ms = 200;    ///< [ms] before an incomplete frame is given up
  int reconnect_initial_ms = 200;  ///< [ms] first reconnect backoff
  int reconnect_max_ms = 5000;     ///< [ms] backoff cap
};

class GigeSource final : public FrameSource {
 public:
  GigeSource(std::string camera_id, GigeOptions options, std::string uri = {});
  ~GigeSource() override;

  int open() override;
  int configure(StreamConfig& config, std::vector<std::string>* adjustments) override;
  int start() override;
  int grab(FrameSlot& slot, int timeout_ms) override;
  int trigger() override;
  int stop() override;
  void close() override;

  /// [bytes] GVSP packet size in effect (after configure()).
  [[nodiscard]] int packet_size() const { return packet_size_; }
  /// Aravis' pixel format code in effect (after configure()).
  [[nodiscard]] std::uint32_t arv_pixel_format() const { return arv_format_; }
  /// Aravis stream statistics: resent and missing packets (after start()).
  void stream_statistics(std::uint64_t* completed, std::uint64_t* failures,
                         std::uint64_t* underruns, std::uint64_t* resent_packets,
                         std::uint64_t* missing_packets) const;

 private:
  struct Impl;
  int OpenCamera();
  int ApplyConfig(StreamConfig& config, std::vector<std::string>* adjustments);
  int StartStream();
  void StopStream();
  void CloseCamera();
  int TryReconnect(int timeout_ms);

  std::string id_;
  GigeOptions options_;
  std::unique_ptr<Impl> impl_;
  std::uint64_t reported_trigger_failures_ = 0;  // of impl_->trigger_failures
  int packet_size_ = 0;
  std::uint32_t arv_format_ = 0;
  int significant_bits_ = 8;
  /// [bytes] a pixel as the camera sends it: 1, or 2 for Mono10..16.
  [[nodiscard]] int CameraBytesPerPixel() const { return significant_bits_ > 8 ? 2 : 1; }
  /// [bytes] one frame of the configured size as the camera sends it.
  [[nodiscard]] std::size_t CameraFrameBytes() const {
    return static_cast<std::size_t>(config_.width) * static_cast<std::size_t>(config_.height) *
           static_cast<std::size_t>(CameraBytesPerPixel());
  }
  std::uint64_t sequence_ = 0;
  bool want_running_ = false;  // a reconnect restarts streaming
  std::int64_t next_attempt_ns_ = 0;
  int backoff_ms_ = 0;
  std::uint64_t attempts_ = 0;
};

}  // namespace tribors::camera
