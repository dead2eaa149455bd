#include "drivers/camera/frame_source.hpp"

#include <cstdarg>
#include <cstdio>

namespace tribors::camera {

const char* PixelFormatName(PixelFormat format) {
  switch (format) {
    case PixelFormat::kGrey8:
      return "grey8";
    case PixelFormat::kGrey16:
      return "grey16";
  }
  return "unknown";
}

const char* TriggerModeName(TriggerMode mode) {
  switch (mode) {
    case TriggerMode::kFreeRun:
      return "free-run";
    case TriggerMode::kSoftware:
      return "software";
    case TriggerMode::kHardware:
      return "hardware";
  }
  return "unknown";
}

const char* SourceStateName(SourceState state) {
  switch (state) {
    case SourceState::kClosed:
      return "closed";
    case SourceState::kOpen:
      return "open";
    case SourceState::kConfigured:
      return "configured";
    case SourceState::kRunning:
      return "running";
    case SourceState::kEnded:
      return "ended";
    case SourceState::kError:
      return "error";
  }
  return "unknown";
}

bool StreamConfig::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (width < 0 || width > 65535) return fail("width must be 0..65535 px");
  if (height < 0 || height > 65535) return fail("height must be 0..65535 px");
  if (BytesPerPixel(pixel_format) == 0) return fail("unknown pixel format");
  if (!(frame_rate_hz >= 0.0) || frame_rate_hz > 100000.0)
    return fail("frame_rate_hz must be 0 (device default) or in (0, 100000]");
  if (exposure_us > 1e8) return fail("exposure_us must be < 1e8 (or negative: unchanged)");
  if (gain_db > 100.0) return fail("gain_db must be <= 100 (or negative: unchanged)");
  if (trigger != TriggerMode::kFreeRun && trigger != TriggerMode::kSoftware &&
      trigger != TriggerMode::kHardware)
    return fail("unknown trigger mode");
  if (trigger_line < 0 || trigger_line > 15) return fail("trigger_line must be 0..15");
  if (buffer_count < 2 || buffer_count > 64) return fail("buffer_count must be 2..64");
  return true;
}

namespace {
void Format(char* out, std::size_t size, const char* format, va_list args) {
  std::vsnprintf(out, size, format, args);
}
}  // namespace

int FrameSource::Fail(int code, const char* format, ...) {
  va_list args;
  va_start(args, format);
  Format(reason_, sizeof(reason_), format, args);
  va_end(args);
  return code;
}

int FrameSource::Fatal(int code, const char* format, ...) {
  va_list args;
  va_start(args, format);
  Format(reason_, sizeof(reason_), format, args);
  va_end(args);
  state_ = SourceState::kError;
  return code;
}

bool FrameSource::PrepareSlot(FrameSlot& slot) const {
  const std::size_t need = frame_bytes();
  if (slot.data == nullptr || slot.capacity < need) return false;
  slot.width = config_.width;
  slot.height = config_.height;
  slot.stride = static_cast<std::ptrdiff_t>(config_.width) * BytesPerPixel(config_.pixel_format);
  slot.format = config_.pixel_format;
  return true;
}

int FrameSource::BeginConfigure(const StreamConfig& config) {
  if (state_ != SourceState::kOpen && state_ != SourceState::kConfigured &&
      state_ != SourceState::kEnded)
    return Fail(-EPIPE, "configure() needs an open, stopped source (state %s)",
                SourceStateName(state_));
  std::string error;
  if (!config.IsValid(&error)) return Fail(-EINVAL, "invalid stream config: %s", error.c_str());
  return 0;
}

std::string FormatValue(double value) {
  char b[32];
  std::snprintf(b, sizeof(b), "%g", value);
  return b;
}

void ReportAdjustment(std::vector<std::string>* adjustments, const char* field,
                      const std::string& asked, const std::string& used) {
  if (adjustments)
    adjustments->push_back(std::string(field) + ": asked " + asked + ", using " + used);
}

}  // namespace tribors::camera
