#include "drivers/camera/replay_source.hpp"

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <utility>

#include "core/util/printable.hpp"
#include "drivers/camera/clock.hpp"
#include "drivers/camera/convert.hpp"

namespace tribors::camera {

ReplaySource::ReplaySource(std::string path, ReplayOptions options, std::string uri)
    : path_(std::move(path)), options_(options) {
  info_.kind = "replay";
  info_.uri = uri.empty() ? "replay:" + path_ : std::move(uri);
  info_.finite = !options_.loop;
}

ReplaySource::~ReplaySource() {
  close();
}

int ReplaySource::open() {
  if (state_ != SourceState::kClosed) close();
  if (int rc = reader_.open(path_); rc != 0) return Fail(rc, "%s", reader_.reason());
  const RecordingHeader& h = reader_.header();
  info_.model = EscapeControl(h.camera_model);  // logged: one line
  info_.serial = EscapeControl(h.camera_serial);
  info_.native_width = reader_.width();
  info_.native_height = reader_.height();
  config_ = StreamConfig{};
  config_.width = reader_.width();
  config_.height = reader_.height();
  config_.pixel_format = reader_.format();
  config_.frame_rate_hz = h.frame_rate_hz;
  config_.exposure_us = h.exposure_us;
  config_.gain_db = h.gain_db;
  stats_ = SourceStats{};
  state_ = SourceState::kOpen;
  reason_[0] = '\0';
  return 0;
}

int ReplaySource::configure(StreamConfig& config, std::vector<std::string>* adjustments) {
  if (int rc = BeginConfigure(config); rc != 0) return rc;
  const RecordingHeader& h = reader_.header();
  const int w = reader_.width(), hgt = reader_.height();
  if (config.width != 0 && config.width != w)
    ReportAdjustment(adjustments, "width", std::to_string(config.width),
                     std::to_string(w) + " (the recording's size)");
  if (config.height != 0 && config.height != hgt)
    ReportAdjustment(adjustments, "height", std::to_string(config.height),
                     std::to_string(hgt) + " (the recording's size)");
  config.width = w;
  config.height = hgt;
  // Grey16 recordings can be delivered as either format; Grey8 recordings only as Grey8.
  if (reader_.format() == PixelFormat::kGrey8 && config.pixel_format != PixelFormat::kGrey8) {
    ReportAdjustment(adjustments, "pixel_format", PixelFormatName(config.pixel_format),
                     "grey8 (the recording's format)");
    config.pixel_format = PixelFormat::kGrey8;
  }
  if (config.frame_rate_hz > 0.0 && config.frame_rate_hz != h.frame_rate_hz)
    ReportAdjustment(adjustments, "frame_rate_hz", FormatValue(config.frame_rate_hz),
                     "the recorded timestamps (pace=recorded|fast)");
  config.frame_rate_hz = h.frame_rate_hz;
  if (config.exposure_us >= 0.0 && config.exposure_us != h.exposure_us)
    ReportAdjustment(adjustments, "exposure_us", FormatValue(config.exposure_us),
                     "the recorded exposure");
  config.exposure_us = h.exposure_us;
  if (config.gain_db >= 0.0 && config.gain_db != h.gain_db)
    ReportAdjustment(adjustments, "gain_db", FormatValue(config.gain_db), "the recorded gain");
  config.gain_db = h.gain_db;
  if (config.trigger != TriggerMode::kFreeRun) {
    ReportAdjustment(adjustments, "trigger", TriggerModeName(config.trigger),
                     "free-run (replay is paced by its timestamps)");
    config.trigger = TriggerMode::kFreeRun;
  }
  config_ = config;
  state_ = SourceState::kConfigured;
  return 0;
}

int ReplaySource::start() {
  if (state_ == SourceState::kOpen) {
    StreamConfig c = config_;
    if (int rc = configure(c, nullptr); rc != 0) return rc;
  }
  if (state_ != SourceState::kConfigured)
    return Fail(-EPIPE, "start() needs a configured source (state %s)", SourceStateName(state_));
  next_ = 0;
  loops_ = 0;
  sequence_ = 0;
  clock_jumps_ = 0;
  base_set_ = false;
  last_interval_ns_ = 0;
  state_ = SourceState::kRunning;
  return 0;
}

bool ReplaySource::IsClockJump(std::int64_t stamp_ns) const {
  if (stamp_ns < last_stamp_ns_) return true;
  std::int64_t gap = 0;
  if (__builtin_sub_overflow(stamp_ns, last_stamp_ns_, &gap)) return true;
  return options_.max_gap_s > 0.0 && static_cast<double>(gap) > options_.max_gap_s * 1e9;
}

int ReplaySource::grab(FrameSlot& slot, int timeout_ms) {
  if (state_ == SourceState::kEnded) return Fail(-ENODATA, "%s: end of recording", path_.c_str());
  if (state_ != SourceState::kRunning)
    return Fail(-EPIPE, "grab() needs a running source (state %s)", SourceStateName(state_));
  if (!PrepareSlot(slot))
    return Fail(-ENOSPC, "slot of %zu bytes is smaller than a %zu-byte frame", slot.capacity,
                frame_bytes());
  const std::uint64_t count = reader_.frame_count();
  if (next_ >= count) {
    if (!options_.loop || count == 0) {
      state_ = SourceState::kEnded;
      return Fail(-ENODATA, "%s: end of recording after %" PRIu64 " frames", path_.c_str(), count);
    }
    next_ = 0;
    ++loops_;
    // The next loop starts one recorded interval after the last frame of this one.
    if (base_set_) {
      // A one-frame recording has no recorded interval: its nominal rate, if it has one (it
      // looped at 200,000 frames per second).
      std::int64_t interval = last_interval_ns_;
      const double rate = reader_.header().frame_rate_hz;
      if (interval == 0 && rate > 0)
        interval = static_cast<std::int64_t>(1e9 / (rate * options_.speed));
      base_clock_ns_ = last_target_ns_ + interval;
      base_stamp_ns_ = INT64_MIN;  // re-based on the first good frame of the loop
    }
  }
  const std::uint64_t index = next_;
  const RecordedFrame f = reader_.frame(index);
  if (f.status != FrameStatus::kOk) {
    ++next_;
    ++stats_.bad;
    return Fail(-EBADMSG, "%s: frame %" PRIu64 " of %" PRIu64 ": %s", path_.c_str(), index, count,
                FrameStatusName(f.status));
  }

  if (options_.pace == ReplayPace::kRecorded) {
    const std::int64_t now = MonotonicNs();
    if (!base_set_) {
      base_set_ = true;
      base_clock_ns_ = now;
      base_stamp_ns_ = f.timestamp_ns;
    } else if (base_stamp_ns_ == INT64_MIN) {
      base_stamp_ns_ = f.timestamp_ns;
    } else if (sequence_ > 0 && IsClockJump(f.timestamp_ns)) {
      // The recorded clock went back (a camera that restarted or reconnected, or camera and
      // system timestamps mixed), or jumped further ahead than any real pause: pace on from
      // here, one recorded interval after the last frame, instead of playing the rest as fast
      // as possible or waiting out the jump.
      base_clock_ns_ = last_target_ns_ + last_interval_ns_;
      base_stamp_ns_ = f.timestamp_ns;
      ++clock_jumps_;
    }
    std::int64_t target = now;
    std::int64_t since_base = 0;
    if (!__builtin_sub_overflow(f.timestamp_ns, base_stamp_ns_, &since_base) && since_base >= 0) {
      // At most about 30 years ahead: no overflow from a crafted timestamp.
      const double ahead = std::min(1e18, static_cast<double>(since_base) / options_.speed);
      target = base_clock_ns_ + static_cast<std::int64_t>(ahead);
    }
    const std::int64_t timeout_ns = static_cast<std::int64_t>(timeout_ms) * 1000000LL;
    if (target - now > timeout_ns) {
      SleepUntilNs(now + timeout_ns);
      ++stats_.timeouts;
      return Fail(-ETIMEDOUT, "no frame within %d ms (next recorded frame is later)", timeout_ms);
    }
    SleepUntilNs(target);
    std::int64_t interval = 0;
    if (sequence_ > 0 && !__builtin_sub_overflow(f.timestamp_ns, last_stamp_ns_, &interval) &&
        interval >= 0 && !IsClockJump(f.timestamp_ns))
      last_interval_ns_ =
          static_cast<std::int64_t>(std::min(1e18, static_cast<double>(interval) / options_.speed));
    last_target_ns_ = target;
    last_stamp_ns_ = f.timestamp_ns;
  }

  const int w = reader_.width(), h = reader_.height();
  if (reader_.format() == config_.pixel_format) {
    const std::ptrdiff_t row = static_cast<std::ptrdiff_t>(w) * BytesPerPixel(reader_.format());
    CopyGrey8(f.pixels, row, static_cast<int>(row), h, slot.data, slot.stride);
  } else {  // Grey16 recording delivered as Grey8
    Grey16ToGrey8(f.pixels, static_cast<std::ptrdiff_t>(w) * 2, w, h, 16, slot.data, slot.stride);
  }
  slot.frame_id = f.frame_id;
  slot.timestamp_ns = f.timestamp_ns;
  slot.sequence = sequence_++;
  ++next_;
  ++stats_.delivered;
  return 0;
}

int ReplaySource::stop() {
  if (state_ == SourceState::kRunning || state_ == SourceState::kEnded)
    state_ = SourceState::kConfigured;
  return 0;
}

void ReplaySource::close() {
  reader_.close();
  state_ = SourceState::kClosed;
}

}  // namespace tribors::camera
