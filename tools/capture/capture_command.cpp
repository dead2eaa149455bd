// `tribors capture`: records frames from any frame source URI into a .trrec recording, with a
// progress line (frame rate, drops) on stderr.
#include <CLI/CLI.hpp>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "drivers/camera/frame_source.hpp"
#include "drivers/camera/recording.hpp"
#include "drivers/camera/uri.hpp"
#include "tools/cli/commands.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"

namespace tribors::tools {
namespace {

using camera::FrameSource;
using camera::StreamConfig;

volatile std::sig_atomic_t g_interrupted = 0;
void OnInterrupt(int) {
  g_interrupted = 1;
}

struct CaptureOptions {
  std::string camera;
  std::string output;
  long frames = 0;
  int timeout_ms = 2000;
  int width = 0;
  int height = 0;
  double fps = 0.0;
  double exposure_us = -1.0;
  double gain_db = -1.0;
  std::string trigger = "free";
  int buffers = 4;
  int max_errors = 20;
  std::string pixel_format = "grey8";
  bool quiet = false;
};

void Copy(char* dst, std::size_t size, const std::string& src) {
  std::snprintf(dst, size, "%s", src.c_str());
}

void RunCapture(const CaptureOptions& o) {
  if (o.frames <= 0 || o.frames > 1000000000000LL)
    throw InputError(Where("--frames", 0, "expected a frame count in 1..1000000000000"));
  // NaN and infinities were taken as "leave the camera's setting" without a word.
  if (!std::isfinite(o.exposure_us) || !std::isfinite(o.gain_db) || !std::isfinite(o.fps))
    throw InputError(Where(!std::isfinite(o.exposure_us) ? "--exposure-us"
                           : !std::isfinite(o.gain_db)   ? "--gain-db"
                                                         : "--fps",
                           0, "expected a finite number"));
  if (o.buffers < 2 || o.buffers > 64)
    throw InputError(Where("--buffers", 0, std::to_string(o.buffers) + ": expected 2..64"));
  if (o.timeout_ms < 1 || o.timeout_ms > 600000)
    throw InputError(
        Where("--timeout-ms", 0, std::to_string(o.timeout_ms) + ": expected 1..600000 [ms]"));
  if (o.max_errors < 1 || o.max_errors > 1000000)
    throw InputError(
        Where("--max-errors", 0, std::to_string(o.max_errors) + ": expected 1..1000000"));
  if (o.pixel_format != "grey8" && o.pixel_format != "grey16")
    throw InputError(
        Where("--pixel-format", 0, "'" + o.pixel_format + "': expected grey8 or grey16"));
  std::string error;
  std::unique_ptr<FrameSource> source = camera::CreateFrameSource(o.camera, &error);
  if (!source) throw InputError(Where("--camera", 0, error));
  // The recording's open truncates its file: not the one a replay camera reads (memory-mapped),
  // nor an image of the images: camera, nor a file among those it reads (a .pgm in its
  // directory was overwritten, then read back as a bad frame).
  camera::SourceUri uri;
  if (camera::ParseSourceUri(o.camera, &uri, &error) == 0)
    if (const camera::SourceFileUse use = camera::SourceReadsFile(uri, o.output))
      throw InputError(Where("-o", 0,
                             "'" + o.output + "': the camera reads it (" +
                                 (use.kind == camera::SourceFileUse::kAmongIts ? "among " : "") +
                                 use.what + ", " + uri.target + "); expected another file"));
  // A FIFO would block the open until a reader comes; a directory or a device is no recording.
  if (const std::string why = OutputFileProblem(o.output); !why.empty())
    throw InputError(Where("-o", 0, "'" + o.output + "': " + why));

  StreamConfig config;
  config.width = o.width;
  config.height = o.height;
  config.frame_rate_hz = o.fps;
  config.exposure_us = o.exposure_us;
  config.gain_db = o.gain_db;
  config.buffer_count = o.buffers;
  config.pixel_format =
      o.pixel_format == "grey16" ? camera::PixelFormat::kGrey16 : camera::PixelFormat::kGrey8;
  if (o.trigger == "free") {
    config.trigger = camera::TriggerMode::kFreeRun;
  } else if (o.trigger == "software") {
    config.trigger = camera::TriggerMode::kSoftware;
  } else if (o.trigger.rfind("line", 0) == 0 && o.trigger.size() > 4 && o.trigger.size() <= 8 &&
             o.trigger.find_first_not_of("0123456789", 4) == std::string::npos) {
    config.trigger = camera::TriggerMode::kHardware;
    config.trigger_line = std::stoi(o.trigger.substr(4));  // at most 4 digits: no overflow
  } else {
    throw InputError(Where("--trigger", 0,
                           "'" + o.trigger + "': expected free, software or lineN (e.g. line0)"));
  }
  std::string invalid;
  if (!config.IsValid(&invalid)) throw InputError(Where("capture options", 0, invalid));

  if (source->open() != 0) throw InputError(Where(o.camera, 0, source->reason()));
  std::vector<std::string> adjustments;
  if (source->configure(config, &adjustments) != 0)
    throw InputError(Where(o.camera, 0, source->reason()));
  for (const std::string& a : adjustments)
    std::fprintf(stderr, "capture: adjusted %s\n", a.c_str());

  camera::RecordingMetadata meta;
  Copy(meta.source_uri, sizeof(meta.source_uri), o.camera);
  Copy(meta.camera_model, sizeof(meta.camera_model), source->info().model);
  Copy(meta.camera_serial, sizeof(meta.camera_serial), source->info().serial);
  meta.exposure_us = config.exposure_us;
  meta.gain_db = config.gain_db;
  meta.frame_rate_hz = config.frame_rate_hz;
  meta.created_unix_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                             std::chrono::system_clock::now().time_since_epoch())
                             .count();
  camera::RecordingWriter writer;
  if (writer.open(o.output, config.width, config.height, config.pixel_format, meta) != 0)
    throw InputError(writer.reason());

  if (source->start() != 0) throw InputError(Where(o.camera, 0, source->reason()));
  camera::OwnedFrame frame(source->frame_bytes());

  g_interrupted = 0;
  auto previous = std::signal(SIGINT, OnInterrupt);
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  auto last_print = t0;
  long written = 0;
  int consecutive_errors = 0;
  std::string stop_reason;
  bool failed = false;
  auto progress = [&](bool final_line) {
    if (o.quiet && !final_line) return;
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    const auto& st = source->stats();
    std::fprintf(
        stderr, "\rcapture: %ld/%ld frames  %.1f fps  dropped %llu  bad %llu  timeouts %llu%s",
        written, o.frames, s > 0 ? static_cast<double>(written) / s : 0.0,
        static_cast<unsigned long long>(st.dropped), static_cast<unsigned long long>(st.bad),
        static_cast<unsigned long long>(st.timeouts), final_line ? "\n" : "   ");
    std::fflush(stderr);
  };
  while (written < o.frames && !g_interrupted) {
    if (config.trigger == camera::TriggerMode::kSoftware) source->trigger();
    const int rc = source->grab(frame.slot(), o.timeout_ms);
    if (rc == 0) {
      if (writer.write(frame.slot()) != 0) {
        stop_reason = writer.reason();
        failed = true;
        break;
      }
      ++written;
      consecutive_errors = 0;
    } else if (rc == -ENODATA) {
      stop_reason = "the source ended after " + std::to_string(written) + " frames";
      break;
    } else if (rc == -EBADMSG || rc == -ETIMEDOUT ||
               (rc == -ENODEV && o.camera.rfind("gige:", 0) == 0)) {
      // Frame-level problems and (GigE) reconnects in progress: keep going, within limits (bad
      // frames too: a looped recording of bad frames spun forever).
      if (++consecutive_errors >= o.max_errors) {
        stop_reason = std::string(source->reason()) + " (" + std::to_string(consecutive_errors) +
                      " consecutive failures)";
        failed = true;
        break;
      }
      if (rc == -EBADMSG && !o.quiet) std::fprintf(stderr, "\ncapture: %s\n", source->reason());
    } else {
      stop_reason = source->reason();
      failed = true;
      break;
    }
    const auto now = Clock::now();
    if (now - last_print > std::chrono::milliseconds(500)) {
      progress(false);
      last_print = now;
    }
  }
  std::signal(SIGINT, previous);
  progress(true);
  source->stop();
  source->close();
  // On disk before "wrote N frames" is printed: a power loss right after capture lost frames,
  // and a write error that only fdatasync reports (NFS, a full thin volume) went unnoticed.
  if (!failed && writer.flush() != 0) {
    stop_reason = writer.reason();
    failed = true;
  }
  if (writer.close() != 0 && !failed) {
    stop_reason = writer.reason();
    failed = true;
  }
  if (g_interrupted) stop_reason = "interrupted";
  if (written == 0 && !failed && !g_interrupted) {
    stop_reason += stop_reason.empty() ? "no frame recorded" : "; no frame recorded";
    failed = true;
  }
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("wrote %ld frames (%dx%d %s) to %s in %.2f s", written, config.width, config.height,
              camera::PixelFormatName(config.pixel_format), o.output.c_str(), s);
  if (!stop_reason.empty()) std::printf(" (stopped: %s)", stop_reason.c_str());
  std::printf("\n");
  if (failed) SetExitCode(kExitFailure);
}

}  // namespace

void AddCaptureCommand(CLI::App& app) {
  auto o = std::make_shared<CaptureOptions>();
  CLI::App* cmd = app.add_subcommand(
      "capture", "Record frames from a camera URI (replay:, images:, v4l2:, gige:) into a .trrec");
  cmd->add_option("--camera", o->camera,
                  "Frame source URI, e.g. gige:192.168.1.20, v4l2:/dev/video0, "
                  "images:/data/img%04d.pgm, replay:run.trrec?pace=fast")
      ->required();
  cmd->add_option("--frames", o->frames, "Number of frames to record")->required();
  cmd->add_option("-o,--output", o->output, "Recording to write (.trrec)")->required();
  cmd->add_option("--timeout-ms", o->timeout_ms, "[ms] grab timeout")->capture_default_str();
  cmd->add_option("--width", o->width, "[px] 0: the device's");
  cmd->add_option("--height", o->height, "[px] 0: the device's");
  cmd->add_option("--fps", o->fps, "[Hz] frame rate, 0: the device's");
  cmd->add_option("--exposure-us", o->exposure_us, "[us] exposure (unchanged if not given)");
  cmd->add_option("--gain-db", o->gain_db, "[dB] gain (unchanged if not given)");
  cmd->add_option("--trigger", o->trigger, "free, software or lineN")->capture_default_str();
  cmd->add_option("--buffers", o->buffers, "Buffers in the source's pool (2..64)")
      ->capture_default_str();
  cmd->add_option("--max-errors", o->max_errors,
                  "Consecutive timeouts, bad frames or losses before giving up (1..1000000)")
      ->capture_default_str();
  cmd->add_option("--pixel-format", o->pixel_format,
                  "grey8 or grey16 (16-bit sources are converted to grey8 unless grey16)")
      ->capture_default_str();
  cmd->add_flag("-q,--quiet", o->quiet, "No progress line");
  cmd->callback([o] { RunCapture(*o); });
}

}  // namespace tribors::tools
