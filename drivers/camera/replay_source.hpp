#pragma once
/// ReplaySource: plays a .trrec recording through the FrameSource interface (`replay:` URIs).
///
/// Pacing: kRecorded waits so that frames come out spaced like their recorded timestamps
/// (divided by `speed`), measured on the steady clock from the first frame played; kFast hands
/// out the next frame at once. With `loop`, the recording restarts after its last frame (one
/// recorded frame interval later); without, grab() returns -ENODATA at the end (state Ended).
/// A bad frame (truncated record, bad header, CRC mismatch) makes grab() return -EBADMSG with
/// the frame index in reason(); the next grab() continues with the following frame.
/// Delivered slots carry the recorded frame id and timestamp (recorded clock); `sequence`
/// counts deliveries. The mapping is the buffer pool: grab() copies one frame into the slot.
/// A recorded clock that goes back, or jumps ahead by more than `max_gap_s`, is a clock jump:
/// the frame after it plays one recorded interval after the last, and pacing goes on from
/// there (a camera clock reset on reconnect, or a corrupt timestamp 30 years ahead, which
/// otherwise stalled the replay in timeouts).

#include <cstdint>
#include <string>
#include <vector>

#include "drivers/camera/frame_source.hpp"
#include "drivers/camera/recording.hpp"

namespace tribors::camera {

enum class ReplayPace { kRecorded, kFast };

struct ReplayOptions {
  ReplayPace pace = ReplayPace::kRecorded;
  bool loop = false;
  double speed = 1.0;  ///< playback speed factor for kRecorded (2: twice as fast)
  /// [s] recorded gaps longer than this are clock jumps (0: waits out any gap)
  double max_gap_s = 60.0;
};

class ReplaySource final : public FrameSource {
 public:
  ReplaySource(std::string path, ReplayOptions options, std::string uri = {});
  ~ReplaySource() override;

  int open() override;
  int configure(StreamConfig& config, std::vector<std::string>* adjustments) override;
  int start() override;
  int grab(FrameSlot& slot, int timeout_ms) override;
  int stop() override;
  void close() override;

  [[nodiscard]] const RecordingReader& reader() const { return reader_; }
  /// Index of the next frame grab() looks at.
  [[nodiscard]] std::uint64_t next_index() const { return next_; }
  /// [loops] completed (loop mode).
  [[nodiscard]] std::uint64_t loops() const { return loops_; }
  /// Clock jumps paced over (the recorded clock going back or a gap over max_gap_s).
  [[nodiscard]] std::uint64_t clock_jumps() const { return clock_jumps_; }

 private:
  // Whether the recorded clock jumps between the last delivered frame and `stamp_ns`.
  [[nodiscard]] bool IsClockJump(std::int64_t stamp_ns) const;

  std::string path_;
  ReplayOptions options_;
  RecordingReader reader_;
  std::uint64_t next_ = 0;
  std::uint64_t loops_ = 0;
  std::uint64_t sequence_ = 0;
  std::uint64_t clock_jumps_ = 0;
  bool base_set_ = false;
  std::int64_t base_clock_ns_ = 0;     // steady clock at the base frame
  std::int64_t base_stamp_ns_ = 0;     // recorded timestamp of the base frame
  std::int64_t last_target_ns_ = 0;    // steady clock target of the last delivered frame
  std::int64_t last_stamp_ns_ = 0;     // recorded timestamp of the last delivered frame
  std::int64_t last_interval_ns_ = 0;  // recorded interval before the last delivered frame
};

}  // namespace tribors::camera
