#include "drivers/io/cell_state.hpp"

namespace tribors::io {

const char* ToString(ResultCode code) {
  switch (code) {
    case ResultCode::kNone:
      return "none";
    case ResultCode::kMatch:
      return "match";
    case ResultCode::kReject:
      return "reject";
    case ResultCode::kFault:
      return "fault";
  }
  return "unknown";
}

const char* ToString(ErrorCode code) {
  switch (code) {
    case ErrorCode::kNone:
      return "none";
    case ErrorCode::kCameraTimeout:
      return "camera_timeout";
    case ErrorCode::kCameraLost:
      return "camera_lost";
    case ErrorCode::kCameraConfig:
      return "camera_config";
    case ErrorCode::kBadFrame:
      return "bad_frame";
    case ErrorCode::kTriggerOverrun:
      return "trigger_overrun";
    case ErrorCode::kReloadFailed:
      return "reload_failed";
    case ErrorCode::kSourceEnded:
      return "source_ended";
    case ErrorCode::kInternal:
      return "internal";
    case ErrorCode::kRecordingFailed:
      return "recording_failed";
    case ErrorCode::kGpioFailed:
      return "gpio_failed";
  }
  return "unknown";
}

}  // namespace tribors::io
