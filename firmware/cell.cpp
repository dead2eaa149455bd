#include "firmware/cell.hpp"

#include <sys/stat.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <opencv2/core.hpp>
#include <thread>
#include <vector>

#include "core/geometry/pose.hpp"
#include "core/model/model_view.hpp"
#include "core/recognizer.hpp"
#include "core/util/crc32.hpp"
#include "drivers/camera/recording.hpp"
#include "drivers/camera/uri.hpp"
#include "drivers/io/gpio.hpp"
#include "drivers/io/modbus_server.hpp"
#include "firmware/log.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/loaded_file.hpp"
#include "tools/common/overlay.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/refine/feature_log.hpp"

namespace tribors::cell {
namespace {

constexpr int kIdleWaitUs = 500;     // poll period while waiting for a trigger
constexpr int kGrabSliceMs = 100;    // a grab waits at most this long per Step()
constexpr int kFreeRunIdleMs = 100;  // pause of an ended / faulted source per Step()
/// [ms] Shutdown() waits this long for a camera call of the reconnect (main.cpp's stop within 1 s).
constexpr int kStopWaitMs = 500;
/// [ms] at most, Shutdown() serves ONLINE = 0 to the connected PLCs before the server stops.
constexpr int kOfflineLingerMs = 250;

void SleepUs(int us) {
  timespec ts{us / 1000000, static_cast<long>(us % 1000000) * 1000L};
  nanosleep(&ts, nullptr);
}

RecognizerLimits LimitsOf(const RecognitionSettings& s) {
  RecognizerLimits l;
  l.time_budget_ms = s.time_budget_ms;
  l.search_segments = s.search_segments;
  l.max_hypotheses = s.max_hypotheses;
  l.stall_hypotheses = s.stall_hypotheses;
  l.batch_triplets = s.batch_triplets;
  l.matches_per_triplet = s.matches_per_triplet;
  l.max_segments = s.max_segments;
  return l;
}

RecognizerOptions OptionsOf(const RecognitionSettings& s) {
  RecognizerOptions o;
  o.min_matched = s.min_matched;
  o.min_explained = s.min_explained;
  o.max_residual_px = s.max_residual_px;
  o.min_matched_share = s.min_matched_share;
  o.min_matched_share_tight = s.min_matched_share_tight;
  o.fitted_edges_evidence = s.fitted_edges_evidence;
  o.fitted_edges_tight_evidence = s.fitted_edges_tight_evidence;
  o.fitted_edges_tight_residual_px = s.fitted_edges_tight_residual_px;
  o.confident_score = s.confident_score;
  o.confident_evidence = s.confident_evidence;
  o.confident_matched_share = s.confident_matched_share;
  o.confident_min_matched = s.confident_min_matched;
  o.distance_margin = s.distance_margin;
  o.min_evidence = s.min_evidence;
  o.min_evidence_tight = s.min_evidence_tight;
  o.min_evidence_tight_matched = s.min_evidence_tight_matched;
  o.max_continuation = s.max_continuation;
  o.min_evidence_margin = s.min_evidence_margin;
  o.start_tilt_rings = s.start_tilt_rings;
  o.region = s.region;
  return o;
}

/// One job: its model (read into memory: a new file copied over it before a reload changes
/// nothing until the reload) and its recognizer. Held by pointer: the recognizer keeps a reference
/// to the view, which must not move when jobs are moved around.
struct Job {
  std::unique_ptr<tools::LoadedFile> file;
  std::unique_ptr<model::ModelView> view = std::make_unique<model::ModelView>();
  std::unique_ptr<Recognizer> recognizer;
};

/// Everything Reload() may replace, built completely before it is swapped in.
struct Brain {
  Camera camera;
  std::vector<Job> jobs;
};

/// Builds calibration, models and recognizers. kExitOk or kExitData/kExitConfig with `error`.
int BuildBrain(const CellConfig& c, Clock& clock, Brain* out, std::string* error) {
  // Each message names the config's key before the file's own (`cell.toml: model.files:
  // /x.trbm: ...`): the file alone did not say which setting to fix.
  try {
    out->camera = tools::LoadCalibration(c.calibration_file);
  } catch (const tools::InputError& e) {
    *error = c.path + ": calibration.file: " + e.what();
    return kExitData;
  }
  if (std::string region_error;
      !c.recognition.region.IsValid(out->camera.width(), out->camera.height(), &region_error)) {
    *error = c.path + ": recognition." + region_error + " (calibration " + c.calibration_file + ")";
    return kExitConfig;
  }
  out->jobs.clear();
  out->jobs.reserve(c.model_files.size());
  for (const std::string& path : c.model_files) {
    Job job;
    try {
      job.file = std::make_unique<tools::LoadedFile>(path);
    } catch (const tools::InputError& e) {
      *error = c.path + ": model.files: " + e.what();
      return kExitData;
    }
    std::string why;
    if (!job.view->Open(job.file->bytes(), &why)) {
      *error = c.path + ": model.files: " + tools::Where(path, 0, why);
      return kExitData;
    }
    job.recognizer = std::make_unique<Recognizer>(*job.view, out->camera, LimitsOf(c.recognition),
                                                  OptionsOf(c.recognition), clock);
    if (!job.recognizer->ok() && job.recognizer->error().rfind("region:", 0) == 0) {
      // The region fits the frame but not once the model's binning shrinks it: the config's
      // region is at fault, not the model (as `tribors detect --region`).
      *error = c.path + ": recognition." + job.recognizer->error() + " (model " + path +
               ", calibration " + c.calibration_file + ")";
      return kExitConfig;
    }
    if (!job.recognizer->ok()) {
      *error = c.path + ": model.files: " +
               tools::Where(path, 0,
                            job.recognizer->error() + " (calibration " + c.calibration_file + ")");
      return kExitData;
    }
    if (!job.recognizer->camera_warning().empty())
      LogWarn("%s: %s (calibration %s)", path.c_str(), job.recognizer->camera_warning().c_str(),
              c.calibration_file.c_str());
    if (const int k = job.recognizer->binning(); k > 1)
      LogInfo("%s: trained for %dx%d frames: the camera's %dx%d are binned by %d", path.c_str(),
              job.recognizer->camera().width(), job.recognizer->camera().height(),
              out->camera.width(), out->camera.height(), k);
    out->jobs.push_back(std::move(job));
  }
  return kExitOk;
}

std::uint32_t ModelCrc(const Job& job) {
  return Crc32(job.file->bytes().data(), job.file->bytes().size());
}

/// The error the PLC sees for a camera that could not be opened, configured and started: the
/// camera is there but does not fit the config (a size other than the calibration's, no Mono
/// format, no software trigger, a trigger line it lacks: -EINVAL, -ENOTSUP), or it is not.
io::ErrorCode CameraErrorOf(int rc) {
  return rc == -EINVAL || rc == -ENOTSUP ? io::ErrorCode::kCameraConfig
                                         : io::ErrorCode::kCameraLost;
}

/// Creates `config`'s overlay directory when it has one. False (with the message in `error`)
/// when it cannot be made; Start() and Reload() refuse such a config.
bool MakeOverlayDir(const CellConfig& config, std::string* error) {
  if (config.overlay_dir.empty()) return true;
  std::error_code ec;
  std::filesystem::create_directories(config.overlay_dir, ec);
  if (std::filesystem::is_directory(config.overlay_dir)) return true;
  *error = config.path + ": overlay.dir: cannot create " + config.overlay_dir;
  return false;
}

camera::TriggerMode CameraTriggerOf(TriggerSource t) {
  switch (t) {
    case TriggerSource::kFreeRun:
      return camera::TriggerMode::kFreeRun;
    case TriggerSource::kModbus:
    case TriggerSource::kGpio:
      return camera::TriggerMode::kSoftware;
    case TriggerSource::kCamera:
      return camera::TriggerMode::kHardware;
  }
  return camera::TriggerMode::kFreeRun;
}

}  // namespace

CellPose ToCellPose(const std::array<double, 9>& cR, const std::array<double, 3>& ct,
                    const double R[9], const double t[3]) {
  double M[9];
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      M[a * 3 + b] = cR[a * 3 + 0] * R[0 * 3 + b] + cR[a * 3 + 1] * R[1 * 3 + b] +
                     cR[a * 3 + 2] * R[2 * 3 + b];
  double p[3];
  for (int a = 0; a < 3; ++a)
    p[a] = cR[a * 3 + 0] * t[0] + cR[a * 3 + 1] * t[1] + cR[a * 3 + 2] * t[2] + ct[a];
  CellPose out{};
  out.x_mm = p[0] * 1000.0;
  out.y_mm = p[1] * 1000.0;
  out.z_mm = p[2] * 1000.0;
  const Eigen::Vector3d rpy =
      RpyDegFromRotation(Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(M));
  out.rx_deg = rpy.x();
  out.ry_deg = rpy.y();
  out.rz_deg = rpy.z();
  return out;
}

struct Cell::Impl {
  CellConfig config;
  CellHooks hooks;
  tools::SteadyClock clock;
  Brain brain;
  int job = 0;

  io::CellState state;
  io::CellStatus st;  // the loop's copy; Store()d into state.status
  std::unique_ptr<io::ModbusServer> modbus;
  std::unique_ptr<io::Gpio> gpio;

  std::unique_ptr<camera::FrameSource> source;
  bool camera_running = false;
  bool software_trigger = false;  // the source accepted TriggerMode::kSoftware
  std::unique_ptr<camera::OwnedFrame> frame;
  bool source_ended = false;  // a finite source that ended stays ended

  // --- camera recovery, off the loop thread ---
  // Reopening a camera that went away blocks: Aravis' discovery and its GVCP commands to a
  // vanished GigE camera (acquisition stop, control release, open) wait 5 x 500 ms each, longer
  // together than WatchdogSec. So while the camera is down the loop hands `source` to this thread
  // and keeps ticking (heartbeat, watchdog, PLC inputs, status); it takes the source back once it
  // runs again. Only the owner touches `source`: the loop, unless recovery_active.
  struct CameraSetup {  // copied at Start (Reload never changes it): the thread reads only this
    CameraSettings camera;
    camera::TriggerMode trigger = camera::TriggerMode::kFreeRun;
    int width = 0, height = 0;  // the calibrated image size
    std::string calibration_file;
  } setup;
  std::thread recovery_thread;
  std::mutex recovery_mu;
  std::condition_variable recovery_cv;
  // Guarded by recovery_mu:
  bool recovery_exit = false;
  bool recovery_busy = false;    // the recovery thread is in a camera call (lock released)
  bool recovery_active = false;  // the recovery thread owns `source`
  bool recovery_done = false;    // the source runs again: the loop takes it back
  bool recovered_software_trigger = false;
  int recovery_delay_ms = 0;
  std::uint64_t recovery_failures = 0;                  // failed reopen attempts
  io::ErrorCode recovery_error = io::ErrorCode::kNone;  // of the last failed attempt
  // The loop's own:
  std::uint64_t seen_recovery_failures = 0;

  camera::RecordingWriter recorder;
  bool recording = false;
  // [recording] features: one feature log per job, tied to its model by CRC-32, a record after
  // each match; the frame, scratch and writers are sized at start (nothing allocated per record).
  std::vector<std::unique_ptr<tools::FeatureLogWriter>> feature_logs;  ///< by job; null = none
  std::vector<std::uint32_t> feature_model_crc;                        ///< by job
  std::vector<std::string> feature_paths;                              ///< by job
  tools::FeatureFrame feature_frame;
  std::vector<std::uint32_t> feature_order, feature_index;
  std::uint64_t overlay_candidates = 0;  ///< results [overlay] select has picked

  // PLC inbox counters already taken.
  std::uint32_t taken_modbus = 0, taken_gpio = 0, seen_acks = 0, seen_clears = 0;
  std::uint32_t modbus_triggers_now = 0, gpio_triggers_now = 0;  ///< read by ReadPlcInputs()
  int seen_gpio_error = 0;
  std::uint64_t seen_cut_pulses = 0;    ///< Gpio::cut_pulses() when last logged
  std::uint64_t bad_frames_in_row = 0;  ///< grab() -EBADMSG since the last good frame
  bool trigger_pending = false;
  std::int64_t trigger_ns = 0;

  CellCounters counters;
  // Frame rate over the last second for STATUS.
  std::int64_t rate_window_ns = 0;
  std::uint64_t rate_window_cycles = 0;
  double fps = 0;

  void Publish() { state.status.Store(st); }

  void SetReady() {
    const bool can_trigger = config.trigger != TriggerSource::kModbus || st.trigger_enabled;
    st.ready = st.online && !st.busy && can_trigger &&
               (!st.result_valid || config.overwrite_unacknowledged);
    if (gpio) gpio->Set(io::GpioOutput::kReady, st.ready);
  }

  void SetError(io::ErrorCode code) {
    st.error_code = code;
    st.error = code != io::ErrorCode::kNone;
    if (gpio) gpio->Set(io::GpioOutput::kFault, st.error);
  }

  /// A standing condition (recording_failed, reload_failed) that outlives the camera errors: the
  /// register holds one code, so a camera timeout or loss may show over it, and when that one
  /// clears by itself (a good frame, the camera back) the standing one shows again instead of 0
  /// (it was lost, and the PLC never heard of the stopped recording again). CLEAR ERROR ends it;
  /// reload_failed also a good reload.
  io::ErrorCode standing_error = io::ErrorCode::kNone;
  void RaiseStanding(io::ErrorCode code) {
    standing_error = code;
    SetError(code);
  }
  /// The end of a camera error that clears by itself.
  void CameraErrorCleared() { SetError(standing_error); }

  // --- camera ---------------------------------------------------------------------------

  /// open + configure + start, by whoever owns `source`; touches nothing but `source` and the
  /// constant `setup`. 0 (and *software_trigger) or a negative code (logged).
  /// Why the last OpenCamera() failed (one line).
  char open_error[512] = {};

  /// A recording or image files: what fails to open at the start will not come by waiting, as a
  /// camera that is unplugged or still booting may.
  bool FileSource() const {
    return source && (source->info().kind == "replay" || source->info().kind == "images");
  }

  /// The camera setup Start() and Check() open the camera with.
  void SetUpCamera(const CellConfig& c) {
    setup.camera = c.camera;
    setup.trigger = CameraTriggerOf(c.trigger);
    setup.width = brain.camera.width();
    setup.height = brain.camera.height();
    setup.calibration_file = c.calibration_file;
  }

  int OpenCamera(bool* software_trigger_out) {
    if (!source) return -ENODEV;
    const char* uri = setup.camera.uri.c_str();
    source->close();
    int rc = source->open();
    if (rc < 0) {
      LogWarn("camera %s: %s", uri, source->reason());
      std::snprintf(open_error, sizeof open_error, "%s", source->reason());
      return rc;
    }
    camera::StreamConfig sc;
    sc.width = setup.width;  // the calibrated image size (a ROI where the sensor is larger)
    sc.height = setup.height;
    sc.pixel_format = camera::PixelFormat::kGrey8;
    sc.exposure_us = setup.camera.exposure_us;
    sc.gain_db = setup.camera.gain_db;
    sc.frame_rate_hz = setup.camera.frame_rate_hz;
    sc.trigger = setup.trigger;
    sc.trigger_line = setup.camera.trigger_line;
    sc.buffer_count = setup.camera.buffer_count;
    std::vector<std::string> adjustments;
    rc = source->configure(sc, &adjustments);
    for (const std::string& a : adjustments)
      LogInfo("camera %s: %s", uri, a.c_str());
    if (rc < 0) {
      LogWarn("camera %s: %s", uri, source->reason());
      std::snprintf(open_error, sizeof open_error, "%s", source->reason());
      return rc;
    }
    if (sc.width != setup.width || sc.height != setup.height) {
      std::snprintf(open_error, sizeof open_error,
                    "delivers %dx%d, the calibration %s expects %dx%d", sc.width, sc.height,
                    setup.calibration_file.c_str(), setup.width, setup.height);
      LogWarn("camera %s: %s", uri, open_error);
      source->close();
      return -EINVAL;
    }
    rc = source->start();
    if (rc < 0) {
      LogWarn("camera %s: %s", uri, source->reason());
      std::snprintf(open_error, sizeof open_error, "%s", source->reason());
      return rc;
    }
    *software_trigger_out = sc.trigger == camera::TriggerMode::kSoftware;
    return 0;
  }

  /// The loop, owning a running source: a frame slot large enough for it (allocates only when
  /// the camera delivers more bytes than any camera before).
  void EnsureFrame() {
    if (!frame || frame->slot().capacity < source->frame_bytes())
      frame = std::make_unique<camera::OwnedFrame>(source->frame_bytes());
  }

  void CameraUp() {
    camera_running = true;
    st.online = true;
    SetReady();
    if (st.error_code == io::ErrorCode::kCameraLost ||
        st.error_code == io::ErrorCode::kCameraTimeout ||
        st.error_code == io::ErrorCode::kCameraConfig || st.error_code == io::ErrorCode::kBadFrame)
      CameraErrorCleared();
  }

  /// The loop gives the source up to the recovery thread (which closes it first).
  void CameraDown(io::ErrorCode why, int rc) {
    LogWarn("camera %s: %s; reconnecting in %d ms", setup.camera.uri.c_str(),
            source && source->reason()[0] ? source->reason() : std::strerror(-rc),
            setup.camera.reconnect_initial_ms);
    camera_running = false;
    st.online = false;
    SetReady();
    SetError(why);
    if (!source) return;
    {
      std::lock_guard<std::mutex> lock(recovery_mu);
      recovery_active = true;
      recovery_done = false;
      recovery_delay_ms = setup.camera.reconnect_initial_ms;
      seen_recovery_failures = recovery_failures;
    }
    recovery_cv.notify_all();
  }

  /// The recovery thread runs `call` (which may block for seconds on a vanished camera) with
  /// recovery_mu released and recovery_busy set, so that StopRecovery() can tell it is there.
  template <typename F>
  void CameraCall(std::unique_lock<std::mutex>& lock, F call) {
    recovery_busy = true;
    lock.unlock();
    call();
    lock.lock();
    recovery_busy = false;
    recovery_cv.notify_all();
  }

  /// The recovery thread: closes the source it was handed, then reopens it with backoff.
  void RecoveryMain() {
    std::unique_lock<std::mutex> lock(recovery_mu);
    for (;;) {
      recovery_cv.wait(lock, [&] { return recovery_exit || (recovery_active && !recovery_done); });
      if (recovery_exit) return;
      const int delay_ms = recovery_delay_ms;
      CameraCall(lock, [&] { source->close(); });
      if (recovery_cv.wait_for(lock, std::chrono::milliseconds(delay_ms),
                               [&] { return recovery_exit; }))
        return;
      bool software = false;
      int rc = 0;
      CameraCall(lock, [&] { rc = OpenCamera(&software); });
      if (rc == 0) {
        recovery_done = true;
        recovered_software_trigger = software;
        lock.unlock();
        recovery_cv.notify_all();
        lock.lock();
        continue;
      }
      recovery_error = CameraErrorOf(rc);
      ++recovery_failures;
      recovery_delay_ms = std::min(delay_ms * 2, setup.camera.reconnect_max_ms);
      LogWarn("camera %s: reconnect attempt failed; next in %d ms", setup.camera.uri.c_str(),
              recovery_delay_ms);
    }
  }

  /// The loop while the camera is down: takes the source back once the recovery thread has it
  /// running again; meanwhile publishes the error of each failed attempt. Waits at most
  /// kFreeRunIdleMs.
  void TryReconnect() {
    if (hooks.alive) hooks.alive();
    bool done = false, software = false;
    std::uint64_t failures = 0;
    io::ErrorCode error = io::ErrorCode::kNone;
    {
      std::unique_lock<std::mutex> lock(recovery_mu);
      recovery_cv.wait_for(lock, std::chrono::milliseconds(kFreeRunIdleMs), [&] {
        return recovery_done || stop_requested.load(std::memory_order_relaxed);
      });
      done = recovery_active && recovery_done;
      if (done) {
        recovery_active = false;
        recovery_done = false;
        software = recovered_software_trigger;
      }
      failures = recovery_failures;
      error = recovery_error;
    }
    if (done) {
      software_trigger = software;
      EnsureFrame();
      ++counters.reconnects;
      LogInfo("camera %s: running again", setup.camera.uri.c_str());
      CameraUp();
      Publish();
      return;
    }
    if (failures != seen_recovery_failures) {
      seen_recovery_failures = failures;
      SetError(error);
      Publish();
    }
  }

  /// Ends the recovery thread. A camera call under way there (closing or reopening a camera
  /// that went away: Aravis waits 5 x 500 ms per GVCP command) is waited for at most `limit`;
  /// false when it is still running then: the thread keeps the source, and a later call (the
  /// destructor's, without a limit) waits for it.
  bool StopRecovery(std::chrono::milliseconds limit = std::chrono::milliseconds::max()) {
    {
      std::unique_lock<std::mutex> lock(recovery_mu);
      recovery_exit = true;
      recovery_cv.notify_all();
      const auto idle = [&] { return !recovery_busy; };
      if (limit == std::chrono::milliseconds::max())
        recovery_cv.wait(lock, idle);
      else if (!recovery_cv.wait_for(lock, limit, idle))
        return false;
    }
    if (recovery_thread.joinable()) recovery_thread.join();
    recovery_active = false;  // the loop owns the source again
    return true;
  }

  // --- PLC inputs -----------------------------------------------------------------------

  /// The GPIO driver's thread reports its failures (a chip that went away, a trigger line that
  /// cannot be read, an output write) through Gpio::error(): logged once, and error gpio_failed
  /// for the PLC while it lasts.
  void CheckGpio() {
    if (!gpio) return;
    const int e = gpio->error();
    if (e != seen_gpio_error) {
      seen_gpio_error = e;
      if (e != 0) LogWarn("gpio: %s (%s)", std::strerror(-e), config.gpio.chip.c_str());
    }
    if (e != 0 && st.error_code == io::ErrorCode::kNone) {
      SetError(io::ErrorCode::kGpioFailed);
      Publish();
    }
    // Results faster than the pulses: logged at the 1st, 10th, 100th, ... such pulse.
    const std::uint64_t cut = gpio->cut_pulses();
    if (cut != seen_cut_pulses && Log10Floor(cut) != Log10Floor(seen_cut_pulses)) {
      LogWarn(
          "gpio: %llu result pulses merged or cut short: results came within gpio.pulse_ms = "
          "%d ms of each other (PASS and REJECT are never active together; the newer result "
          "wins); make pulse_ms shorter than the time between triggers",
          static_cast<unsigned long long>(cut), config.gpio.pulse_ms);
    }
    seen_cut_pulses = cut;
  }

  /// -1 for 0, else floor(log10(n)).
  static int Log10Floor(std::uint64_t n) {
    int k = -1;
    for (; n > 0; n /= 10)
      ++k;
    return k;
  }

  void ReadPlcInputs() {
    // The trigger counters first: the Modbus server stores its edge last, so the job, enable
    // level, acks and clears read below are at least as new as the trigger taken.
    modbus_triggers_now = state.control.modbus_triggers.load(std::memory_order_acquire);
    gpio_triggers_now = state.control.gpio_triggers.load(std::memory_order_acquire);
    const std::uint32_t acks = state.control.acks.load(std::memory_order_acquire);
    if (acks != seen_acks) {
      seen_acks = acks;
      st.result_valid = false;
    }
    const std::uint32_t clears = state.control.clear_errors.load(std::memory_order_acquire);
    if (clears != seen_clears) {
      seen_clears = clears;
      // Camera faults clear themselves when the camera is back; everything else clears here.
      standing_error = io::ErrorCode::kNone;
      if (camera_running || (st.error_code != io::ErrorCode::kCameraLost &&
                             st.error_code != io::ErrorCode::kCameraConfig))
        SetError(io::ErrorCode::kNone);
    }
    st.trigger_enabled = state.control.trigger_enable.load(std::memory_order_acquire);
    const std::uint16_t want = state.control.job.load(std::memory_order_acquire);
    if (want != job && want < brain.jobs.size()) {
      LogInfo("job %u -> %u (%s)", static_cast<unsigned>(job), static_cast<unsigned>(want),
              config.model_files[want].c_str());
      job = want;
      st.job = want;
    }
  }

  /// True when a trigger is to be served now (taking it from the inbox).
  bool TakeTrigger() {
    std::uint32_t now = 0;
    std::uint32_t* taken = nullptr;
    if (config.trigger == TriggerSource::kModbus) {
      now = modbus_triggers_now;
      taken = &taken_modbus;
    } else if (config.trigger == TriggerSource::kGpio) {
      now = gpio_triggers_now;
      taken = &taken_gpio;
    } else {
      return true;  // free run / camera hardware trigger: every frame is a cycle
    }
    if (now == *taken) return false;
    const std::uint32_t n = now - *taken;
    *taken = now;
    if (config.trigger == TriggerSource::kModbus) st.triggers_taken = now;
    SetReady();       // with the inputs of this step: enable + trigger written together is served
    if (!st.ready) {  // not enabled, busy, offline or result unacknowledged
      st.missed_triggers += n;
      if (st.error_code == io::ErrorCode::kNone) SetError(io::ErrorCode::kTriggerOverrun);
      LogWarn("trigger ignored: %s", !st.online            ? "camera offline"
                                     : st.result_valid     ? "result not acknowledged"
                                     : !st.trigger_enabled ? "trigger not enabled"
                                                           : "busy");
      Publish();
      return false;
    }
    st.missed_triggers += n - 1;  // edges that arrived together count as one trigger
    return true;
  }

  // --- one cycle ------------------------------------------------------------------------

  void PublishResult(io::ResultCode code, const Result* r, std::uint64_t frame_id) {
    st.result_code = code;
    st.result_id += 1;
    st.busy = false;
    st.result_valid = true;
    st.pass = code == io::ResultCode::kMatch;
    st.reject = code == io::ResultCode::kReject;
    st.reject_reason =
        r && code == io::ResultCode::kReject ? static_cast<std::uint16_t>(r->reason) : 0;
    if (r && code == io::ResultCode::kMatch) {
      double R[9], t[3];
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b)
          R[a * 3 + b] = r->camera_from_model.R(a, b);
        t[a] = r->camera_from_model.t[a];
      }
      const CellPose p = ToCellPose(config.camera_to_cell_R, config.camera_to_cell_t, R, t);
      st.x_mm = static_cast<float>(p.x_mm);
      st.y_mm = static_cast<float>(p.y_mm);
      st.z_mm = static_cast<float>(p.z_mm);
      st.rx_deg = static_cast<float>(p.rx_deg);
      st.ry_deg = static_cast<float>(p.ry_deg);
      st.rz_deg = static_cast<float>(p.rz_deg);
      st.score = r->score;
      st.pose_sigma_px = r->vertex_sigma_px;
      st.edge_contrast_grey = r->edge_contrast;
      st.lines_matched = static_cast<std::uint16_t>(r->lines_matched);
      st.view_class = static_cast<std::uint16_t>(r->view_class);
      st.object = static_cast<std::uint16_t>(r->object);
    } else {
      st.x_mm = st.y_mm = st.z_mm = st.rx_deg = st.ry_deg = st.rz_deg = 0;
      st.score = r ? r->score : 0;
      st.pose_sigma_px = 0;
      st.edge_contrast_grey = 0;
      st.lines_matched = 0;
      st.view_class = st.object = 0;
    }
    st.processing_us = r ? static_cast<std::uint32_t>(r->time_ns / 1000) : 0;
    // The result lines first, then BUSY off, then READY (SetReady): a PLC that samples PASS
    // and REJECT when BUSY falls or READY rises sees them (the driver applies them in that
    // order too).
    if (gpio) {
      if (code == io::ResultCode::kMatch) gpio->Pulse(io::GpioOutput::kPass);
      if (code == io::ResultCode::kReject) gpio->Pulse(io::GpioOutput::kReject);
      gpio->Set(io::GpioOutput::kBusy, false);
    }
    SetReady();
    Publish();
    counters.last_trigger_to_result_ns = trigger_pending ? clock.NowNs() - trigger_ns : 0;
    trigger_pending = false;
    switch (code) {
      case io::ResultCode::kMatch:
        ++counters.matches;
        break;
      case io::ResultCode::kReject:
        ++counters.rejects;
        break;
      default:
        ++counters.faults;
    }
    if (config.log_results) {
      if (code == io::ResultCode::kMatch) {
        // Two formats of at most 14 conversions each (firmware/log.hpp: no allocation).
        char pose[160];
        std::snprintf(pose, sizeof pose, "x %.2f y %.2f z %.2f mm rx %.2f ry %.2f rz %.2f deg",
                      st.x_mm, st.y_mm, st.z_mm, st.rx_deg, st.ry_deg, st.rz_deg);
        LogResult(
            "result %u frame %llu job %d match view %u %s score %.3f lines %u sigma %.2f px "
            "contrast %.1f grey %.2f ms",
            st.result_id, static_cast<unsigned long long>(frame_id), job, st.view_class, pose,
            st.score, st.lines_matched, st.pose_sigma_px, st.edge_contrast_grey,
            st.processing_us / 1000.0);
      } else if (code == io::ResultCode::kReject)
        LogResult("result %u frame %llu job %d reject %s %.2f ms", st.result_id,
                  static_cast<unsigned long long>(frame_id), job, ToString(r->reason),
                  st.processing_us / 1000.0);
      else
        LogResult("result %u fault %s", st.result_id, io::ToString(st.error_code));
    }
  }

  void BeginCycle() {
    st.busy = true;
    st.ready = false;
    st.acquisition_id += 1;
    if (gpio) {
      gpio->Set(io::GpioOutput::kBusy, true);
      gpio->Set(io::GpioOutput::kReady, false);
    }
    Publish();
  }

  /// Grabs one frame for the current cycle. 0, or a negative code after handling the fault.
  int Grab(bool triggered) {
    camera::FrameSlot& slot = frame->slot();
    if (triggered && !source->info().finite) {
      // A live camera: drop what is queued (at most its buffer pool), so the frame is taken
      // after the trigger, not before it. Streaming freely, that is every frame since the last
      // cycle; on a software trigger, a frame that came after its own trigger had timed out,
      // which would otherwise be taken for this trigger's (and every later result would be
      // one frame behind).
      int dropped = 0;
      while (dropped <= config.camera.buffer_count && source->grab(slot, 0) == 0)
        ++dropped;
      if (software_trigger && dropped > 0)
        LogWarn(
            "camera %s: %d frame(s) queued before the software trigger dropped (late frames "
            "of earlier triggers)",
            config.camera.uri.c_str(), dropped);
    }
    if (triggered && software_trigger) {
      const int rc = source->trigger();
      if (rc < 0)
        LogWarn("camera %s: software trigger: %s", config.camera.uri.c_str(), source->reason());
    }
    // The camera's own trigger: a frame comes when the line fires, maybe minutes apart. One
    // slice per Step, so the PLC's acks, enable and job show between frames and stop and reload
    // requests are seen.
    const int wait_ms = config.trigger == TriggerSource::kCamera
                            ? std::min<int>(config.camera.timeout_ms, kGrabSliceMs)
                            : config.camera.timeout_ms;
    const std::int64_t deadline = clock.NowNs() + static_cast<std::int64_t>(wait_ms) * 1000000LL;
    for (;;) {
      const std::int64_t left_ms = (deadline - clock.NowNs()) / 1000000LL;
      state.heartbeat.fetch_add(1, std::memory_order_relaxed);  // alive while it waits
      if (hooks.alive) hooks.alive();
      const int rc =
          source->grab(slot, static_cast<int>(std::clamp<std::int64_t>(left_ms, 0, kGrabSliceMs)));
      if (rc == -ETIMEDOUT && clock.NowNs() < deadline && !stop_requested) continue;
      return rc;
    }
  }

  void Cycle() {
    const bool triggered =
        config.trigger == TriggerSource::kModbus || config.trigger == TriggerSource::kGpio;
    if (!camera_running) {
      if (triggered) TakeTrigger();  // not ready: counted as missed
      TryReconnect();
      // The PLC's acks, enable level and job show while the camera is away, too.
      SetReady();
      Publish();
      return;
    }
    if (triggered) {
      if (!TakeTrigger()) {
        SetReady();
        Publish();
        SleepUs(kIdleWaitUs);
        return;
      }
      trigger_pending = true;
      trigger_ns = clock.NowNs();
      BeginCycle();
    } else if (st.result_valid && !config.overwrite_unacknowledged &&
               config.trigger == TriggerSource::kFreeRun) {
      // Free run waits for the PLC's ack unless overwriting is allowed.
      SetReady();
      Publish();
      SleepUs(kIdleWaitUs);
      return;
    }
    const int rc = Grab(triggered);
    if (rc == -ETIMEDOUT) {
      if (stop_requested && triggered) {
        PublishResult(io::ResultCode::kFault, nullptr, 0);
        return;
      }
      if (!triggered && config.trigger == TriggerSource::kCamera) {  // no trigger yet
        SetReady();
        Publish();
        return;
      }
      SetError(io::ErrorCode::kCameraTimeout);
      LogWarn("camera %s: no frame within %d ms", config.camera.uri.c_str(),
              config.camera.timeout_ms);
      if (triggered) PublishResult(io::ResultCode::kFault, nullptr, 0);
      Publish();
      return;
    }
    if (rc == -ENODATA) {
      LogInfo("camera %s: the recording/sequence ended", config.camera.uri.c_str());
      source->stop();
      camera_running = false;
      st.online = false;
      SetError(io::ErrorCode::kSourceEnded);
      source_ended = true;
      if (triggered) PublishResult(io::ResultCode::kFault, nullptr, 0);
      SetReady();
      Publish();
      return;
    }
    if (rc == -EBADMSG) {
      // A camera that sends only frames of another kind (its region or format changed by
      // another program) does so at its frame rate: logged at the 1st, 10th, 100th, ... in a row.
      ++bad_frames_in_row;
      if (Log10Floor(bad_frames_in_row) != Log10Floor(bad_frames_in_row - 1)) {
        if (bad_frames_in_row == 1)
          LogWarn("camera %s: %s", config.camera.uri.c_str(), source->reason());
        else
          LogWarn("camera %s: %llu bad frames in a row, the last: %s", config.camera.uri.c_str(),
                  static_cast<unsigned long long>(bad_frames_in_row), source->reason());
      }
      SetError(io::ErrorCode::kBadFrame);
      if (triggered) PublishResult(io::ResultCode::kFault, nullptr, 0);
      Publish();
      return;
    }
    if (rc < 0) {
      CameraDown(io::ErrorCode::kCameraLost, rc);
      if (triggered) PublishResult(io::ResultCode::kFault, nullptr, 0);
      Publish();
      return;
    }
    bad_frames_in_row = 0;
    const camera::FrameSlot& slot = frame->slot();
    if (config.trigger == TriggerSource::kCamera && st.result_valid &&
        !config.overwrite_unacknowledged) {
      // A hardware trigger while the last result is unacknowledged: not ready, so it is missed,
      // as a Modbus or GPIO trigger would be; the result the PLC has not read stays.
      st.missed_triggers += 1;
      if (st.error_code == io::ErrorCode::kNone) SetError(io::ErrorCode::kTriggerOverrun);
      LogWarn("trigger ignored: result not acknowledged (camera trigger, frame %llu)",
              static_cast<unsigned long long>(slot.frame_id));
      SetReady();
      Publish();
      return;
    }
    if (!trigger_pending) {
      trigger_pending = true;  // free run: the frame is the trigger
      trigger_ns = clock.NowNs();
      BeginCycle();
    }
    if (st.error_code == io::ErrorCode::kCameraTimeout || st.error_code == io::ErrorCode::kBadFrame)
      CameraErrorCleared();
    Recognizer& rec = *brain.jobs[static_cast<std::size_t>(job)].recognizer;
    const Result r = rec.Recognize(slot.view());
    ++counters.cycles;
    ++rate_window_cycles;
    counters.last_frame_id = slot.frame_id;
    st.frames += 1;
    const io::ResultCode code =
        r.status == Status::kMatch ? io::ResultCode::kMatch : io::ResultCode::kReject;
    PublishResult(code, &r, slot.frame_id);
    // Diagnostics after the result is out, so that the PLC does not wait for the disk.
    const bool reject = code == io::ResultCode::kReject;
    if (recording && (config.record_select == SaveSelect::kAll || reject)) RecordFrame(slot);
    if (!reject && static_cast<std::size_t>(job) < feature_logs.size() &&
        feature_logs[static_cast<std::size_t>(job)])
      LogFeatures(rec, r, slot.frame_id);
    if (!config.overlay_dir.empty() && (config.overlay_select == SaveSelect::kAll || reject) &&
        ++overlay_candidates % static_cast<std::uint64_t>(config.overlay_every) == 0)
      WriteOverlay(rec, r, slot);
  }

  void LogFeatures(const Recognizer& rec, const Result& r, std::uint64_t frame_id) {
    const auto j = static_cast<std::size_t>(job);
    char name[32];
    std::snprintf(name, sizeof name, "frame %llu", static_cast<unsigned long long>(frame_id));
    int dropped = 0;
    tools::FillFeatureFrame(name, frame_id, r, rec.last_segments(), rec.last_matches(),
                            feature_order, feature_index, &feature_frame, &dropped);
    try {
      feature_logs[j]->Append(feature_frame);
    } catch (const tools::InputError& e) {
      LogWarn("features stopped: %s", e.what());
      feature_logs[j].reset();
      RaiseStanding(io::ErrorCode::kRecordingFailed);  // recognition goes on; the PLC is told
      Publish();
    }
  }

  /// Opens a feature log per job; false with `error` when one cannot be created.
  bool OpenFeatureLogs(std::string* error) {
    const std::size_t n = brain.jobs.size();
    feature_logs.clear();
    feature_logs.resize(n);
    feature_model_crc.assign(n, 0);
    feature_paths.assign(n, std::string());
    for (std::size_t i = 0; i < n; ++i) {
      const Job& jb = brain.jobs[i];
      tools::FeatureLogInfo info;
      info.model_crc = feature_model_crc[i] = ModelCrc(jb);
      info.model_bytes = jb.file->bytes().size();
      info.model_name = std::filesystem::path(config.model_files[i]).filename().string();
      info.image_width = jb.recognizer->camera().width();  // the model's frame (binned)
      info.image_height = jb.recognizer->camera().height();
      feature_paths[i] = FeatureLogPath(config.record_features, i, n);
      try {
        feature_logs[i] = std::make_unique<tools::FeatureLogWriter>(feature_paths[i], info);
      } catch (const tools::FeatureLogIoError& e) {
        if (e.error() != ENOSPC && e.error() != EDQUOT && e.error() != EFBIG) {
          *error = config.path + ": recording.features: " + e.what();
          return false;
        }
        // A full disk is a runtime condition (as for recordings): the cell runs without it.
        LogWarn("features not started: %s", e.what());
        standing_error = io::ErrorCode::kRecordingFailed;
        if (st.error_code == io::ErrorCode::kNone) SetError(io::ErrorCode::kRecordingFailed);
      } catch (const tools::InputError& e) {
        *error = config.path + ": recording.features: " + e.what();
        return false;
      }
    }
    SizeFeatureScratch();
    return true;
  }

  void SizeFeatureScratch() {
    const auto segments = static_cast<std::size_t>(config.recognition.max_segments);
    feature_order.resize(segments);
    feature_index.resize(segments);
    feature_frame.segments.reserve(tools::kMaxLoggedSegments);
    feature_frame.matches.reserve(tools::kMaxLoggedSegments);
    feature_frame.image.reserve(32);
  }

  /// After a reload: a job whose model has the CRC of a running log keeps that log; the other
  /// logs are closed (a log belongs to one model), and a job with a new model gets none until
  /// the service restarts.
  void ReassignFeatureLogs() {
    if (feature_logs.empty()) return;
    const std::size_t n = brain.jobs.size();
    std::vector<std::unique_ptr<tools::FeatureLogWriter>> logs(n);
    std::vector<std::uint32_t> crcs(n, 0);
    std::vector<std::string> paths(n);
    for (std::size_t i = 0; i < n; ++i) {
      crcs[i] = ModelCrc(brain.jobs[i]);
      for (std::size_t k = 0; k < feature_logs.size(); ++k)
        if (feature_logs[k] && feature_model_crc[k] == crcs[i]) {
          logs[i] = std::move(feature_logs[k]);
          paths[i] = feature_paths[k];
          break;
        }
      if (!logs[i])
        LogWarn(
            "features: job %zu (%s) has no feature log until a restart: its model is not one "
            "a log was started with",
            i, config.model_files[i].c_str());
    }
    for (std::size_t k = 0; k < feature_logs.size(); ++k)
      if (feature_logs[k]) {
        CloseFeatureLog(*feature_logs[k], feature_paths[k]);
        LogInfo("features: %s closed: its model is no longer loaded", feature_paths[k].c_str());
      }
    feature_logs = std::move(logs);
    feature_model_crc = std::move(crcs);
    feature_paths = std::move(paths);
    SizeFeatureScratch();
  }

  static void CloseFeatureLog(tools::FeatureLogWriter& log, const std::string& path) {
    try {
      log.Close();
    } catch (const tools::InputError& e) {
      LogWarn("features: %s", e.what());
    }
    LogInfo("features: %llu frame(s) in %s", static_cast<unsigned long long>(log.count()),
            path.c_str());
  }

  void RecordFrame(const camera::FrameSlot& slot) {
    if (recorder.write(slot) < 0) {
      LogWarn("recording stopped: %s", recorder.reason());
      recorder.close();
      recording = false;
      RaiseStanding(io::ErrorCode::kRecordingFailed);  // recognition goes on; the PLC is told
      Publish();
    } else if (config.record_max_frames > 0 &&
               recorder.frame_count() >= static_cast<std::uint64_t>(config.record_max_frames)) {
      recorder.close();
      recording = false;
      LogInfo("recording %s: %d frames written", config.record_frames.c_str(),
              config.record_max_frames);
    }
  }

  /// Diagnostics only (allocates: OpenCV drawing and PNG encoding).
  void WriteOverlay(const Recognizer& rec, const Result& r, const camera::FrameSlot& slot) {
    const cv::Mat grey(slot.height, slot.width, CV_8UC1, slot.data,
                       static_cast<std::size_t>(slot.stride));
    const bool match = r.status == Status::kMatch;
    char label[96];
    std::snprintf(label, sizeof label, "#%u %s %.2f", st.result_id,
                  match ? "match" : ToString(r.reason), static_cast<double>(r.score));
    char path[1024];
    std::snprintf(path, sizeof path, "%s/result_%06u.png", config.overlay_dir.c_str(),
                  st.result_id);
    try {
      tools::WriteImage(
          path, tools::DrawRecognitionOverlay(grey, rec.last_segments(), rec.last_visible(), match,
                                              label, rec.region(), rec.binning()));
    } catch (const tools::InputError& e) {
      LogWarn("overlay: %s", e.what());
    }
  }

  std::atomic<bool> stop_requested{false};
};

Cell::Cell(CellConfig config, CellHooks hooks) : impl_(std::make_unique<Impl>()) {
  impl_->config = std::move(config);
  impl_->hooks = std::move(hooks);
}

Cell::~Cell() {
  impl_->StopRecovery();  // first: also a camera call an earlier Shutdown() left running
  Shutdown();
}

int Cell::Start(std::string* error) {
  Impl& m = *impl_;
  const CellConfig& c = m.config;
  int rc = BuildBrain(c, m.clock, &m.brain, error);
  if (rc != kExitOk) return rc;
  if (!c.record_features.empty() && !m.OpenFeatureLogs(error)) return kExitConfig;
  m.job = c.start_job;
  m.st.job = static_cast<std::uint16_t>(c.start_job);
  m.st.job_count = static_cast<std::uint16_t>(m.brain.jobs.size());
  m.state.control.job.store(static_cast<std::uint16_t>(c.start_job));

  std::string why;
  m.source = m.hooks.make_source ? m.hooks.make_source(c.camera.uri, &why)
                                 : camera::CreateFrameSource(c.camera.uri, &why);
  if (!m.source) {
    *error = c.path + ": camera.uri: " + why;
    return kExitConfig;
  }
  m.SetUpCamera(c);
  rc = m.OpenCamera(&m.software_trigger);
  if (rc != 0 && m.FileSource()) {
    // A recording or an image sequence that cannot be played is a config error, as at --check;
    // reconnecting to it retried forever.
    *error = c.path + ": camera.uri: " + m.open_error;
    return kExitConfig;
  }
  if (!m.recovery_thread.joinable()) m.recovery_thread = std::thread([&m] { m.RecoveryMain(); });
  if (rc == 0) {
    m.EnsureFrame();
    m.CameraUp();
  } else {
    m.CameraDown(CameraErrorOf(rc), rc);
  }
  if (!m.frame) {
    // The camera never opened: size the slot from the calibration so a later reconnect does
    // not have to allocate.
    m.frame =
        std::make_unique<camera::OwnedFrame>(static_cast<std::size_t>(m.brain.camera.width()) *
                                             static_cast<std::size_t>(m.brain.camera.height()));
  }

  if (!c.record_frames.empty()) {
    camera::RecordingMetadata meta{};
    const int rc_rec = m.recorder.open(c.record_frames, m.brain.camera.width(),
                                       m.brain.camera.height(), camera::PixelFormat::kGrey8, meta);
    if (rc_rec == -ENOSPC || rc_rec == -EDQUOT || rc_rec == -EFBIG) {
      // A full disk is a runtime condition, not a config error: the cell runs without its
      // diagnostics recording (as when the disk fills up while recording).
      LogWarn("recording not started: %s", m.recorder.reason());
      m.standing_error = io::ErrorCode::kRecordingFailed;
      if (m.st.error_code == io::ErrorCode::kNone) m.SetError(io::ErrorCode::kRecordingFailed);
    } else if (rc_rec < 0) {
      *error = c.path + ": recording.frames: " + m.recorder.reason();
      return kExitConfig;
    } else {
      m.recording = true;
    }
  }
  if (!MakeOverlayDir(c, error)) return kExitConfig;

  if (c.modbus_enabled) {
    io::ModbusServerOptions mo = c.modbus;
    mo.job_count = static_cast<int>(m.brain.jobs.size());
    m.modbus = std::make_unique<io::ModbusServer>(mo, m.state);
    if (m.modbus->Start() < 0) {
      *error = m.modbus->reason();
      return kExitFailure;
    }
    LogInfo("modbus: listening on %s:%d", mo.listen_address.c_str(), m.modbus->port());
  }
  m.gpio = std::make_unique<io::Gpio>(c.gpio, m.state);
  if (m.gpio->Start() < 0) {
    *error = m.gpio->reason();
    return kExitFailure;
  }
  m.SetError(m.st.error_code);
  m.SetReady();
  m.Publish();
  m.rate_window_ns = m.clock.NowNs();
  return kExitOk;
}

int Cell::Check(std::string* error) {
  Impl& m = *impl_;
  const int rc = BuildBrain(m.config, m.clock, &m.brain, error);
  if (rc != kExitOk) return rc;
  const CellConfig& c = m.config;
  std::string why;
  m.source = camera::CreateFrameSource(c.camera.uri, &why);
  if (!m.source) {
    *error = c.path + ": camera.uri: " + why;
    return kExitConfig;
  }
  // A recording or image files are opened and configured as Start() would (their frame size
  // against the calibration); a device is not touched: the running service may hold it.
  if (m.FileSource()) {
    m.SetUpCamera(c);
    bool software_trigger = false;
    const int open_rc = m.OpenCamera(&software_trigger);
    m.source->close();
    if (open_rc != 0) {
      *error = c.path + ": camera.uri: " + m.open_error;
      return kExitConfig;
    }
  }
  // The outputs Start() creates: each can be made, without making it.
  // OutputFileProblem also checks that the directory can be written.
  auto output_problem = [&](const char* key, const std::string& path) {
    const std::string problem = path.empty() ? "" : tools::OutputFileProblem(path);
    if (!problem.empty()) *error = c.path + ": " + key + ": " + path + ": " + problem;
    return !problem.empty();
  };
  if (output_problem("recording.frames", c.record_frames)) return kExitConfig;
  for (std::size_t k = 0; !c.record_features.empty() && k < m.brain.jobs.size(); ++k)
    if (output_problem("recording.features",
                       FeatureLogPath(c.record_features, k, m.brain.jobs.size())))
      return kExitConfig;
  if (!c.overlay_dir.empty())
    if (const std::string why = tools::OutputDirProblem(c.overlay_dir); !why.empty()) {
      *error = c.path + ": overlay.dir: cannot create " + c.overlay_dir + " (" + why + ")";
      return kExitConfig;
    }
  return kExitOk;
}

void Cell::Step() {
  Impl& m = *impl_;
  ++m.counters.steps;
  m.state.heartbeat.fetch_add(1, std::memory_order_relaxed);
  m.ReadPlcInputs();
  m.CheckGpio();
  if (!m.camera_running && m.source_ended) {
    m.SetReady();
    if (m.config.trigger == TriggerSource::kModbus || m.config.trigger == TriggerSource::kGpio)
      m.TakeTrigger();  // not ready: counted as missed
    m.Publish();
    SleepUs(kIdleWaitUs * 4);
  } else {
    m.Cycle();
  }
  const std::int64_t now = m.clock.NowNs();
  if (now - m.rate_window_ns >= 1000000000LL) {
    m.fps = static_cast<double>(m.rate_window_cycles) * 1e9 /
            static_cast<double>(now - m.rate_window_ns);
    m.rate_window_ns = now;
    m.rate_window_cycles = 0;
  }
}

bool Cell::Reload(const CellConfig& config, std::string* error) {
  Impl& m = *impl_;
  Brain fresh;
  const int rc = BuildBrain(config, m.clock, &fresh, error);
  if (rc == kExitOk && config.start_job >= static_cast<int>(fresh.jobs.size())) {
    *error = config.path + ": model.job: out of range";
  } else if (rc == kExitOk && !MakeOverlayDir(config, error)) {
    // *error says why
  } else if (rc == kExitOk && (fresh.camera.width() != m.brain.camera.width() ||
                               fresh.camera.height() != m.brain.camera.height())) {
    *error = config.calibration_file +
             ": image size differs from the running camera's; restart "
             "to change cameras";
  } else if (rc == kExitOk) {
    const auto restart_only = [&](bool changed, const char* what) {
      if (changed) LogWarn("reload: %s changed; restart the service to apply it", what);
    };
    const CameraSettings &now_cam = m.config.camera, &new_cam = config.camera;
    restart_only(new_cam.uri != now_cam.uri, "camera.uri");
    restart_only(new_cam.exposure_us != now_cam.exposure_us, "camera.exposure_us");
    restart_only(new_cam.gain_db != now_cam.gain_db, "camera.gain_db");
    restart_only(new_cam.frame_rate_hz != now_cam.frame_rate_hz, "camera.frame_rate_hz");
    restart_only(new_cam.trigger_line != now_cam.trigger_line, "camera.trigger_line");
    restart_only(new_cam.buffer_count != now_cam.buffer_count, "camera.buffer_count");
    restart_only(new_cam.timeout_ms != now_cam.timeout_ms, "camera.timeout_ms");
    restart_only(new_cam.reconnect_initial_ms != now_cam.reconnect_initial_ms ||
                     new_cam.reconnect_max_ms != now_cam.reconnect_max_ms,
                 "camera.reconnect_initial_ms / reconnect_max_ms");
    restart_only(config.trigger != m.config.trigger, "trigger.mode");
    const io::ModbusServerOptions &now_mb = m.config.modbus, &new_mb = config.modbus;
    restart_only(config.modbus_enabled != m.config.modbus_enabled, "modbus.enabled");
    restart_only(new_mb.port != now_mb.port, "modbus.port");
    restart_only(new_mb.listen_address != now_mb.listen_address, "modbus.listen_address");
    restart_only(new_mb.max_clients != now_mb.max_clients, "modbus.max_clients");
    restart_only(new_mb.allowed_clients != now_mb.allowed_clients, "modbus.allowed_clients");
    restart_only(new_mb.word_order != now_mb.word_order, "modbus.word_order");
    restart_only(new_mb.unit_id != now_mb.unit_id, "modbus.unit_id");
    restart_only(new_mb.idle_timeout_ms != now_mb.idle_timeout_ms, "modbus.idle_timeout_ms");
    const auto same_line = [](const io::GpioLineConfig& a, const io::GpioLineConfig& b) {
      return a.offset == b.offset && a.name == b.name && a.active_low == b.active_low;
    };
    const io::GpioOptions &now_io = m.config.gpio, &new_io = config.gpio;
    bool gpio_changed =
        new_io.backend != now_io.backend || new_io.chip != now_io.chip ||
        new_io.consumer != now_io.consumer || !same_line(new_io.trigger, now_io.trigger) ||
        new_io.trigger_edge != now_io.trigger_edge || new_io.debounce_us != now_io.debounce_us ||
        new_io.pulse_ms != now_io.pulse_ms;
    for (int k = 0; k < static_cast<int>(io::GpioOutput::kCount); ++k)
      gpio_changed |= !same_line(new_io.outputs[k], now_io.outputs[k]);
    restart_only(gpio_changed, "gpio");
    restart_only(config.record_frames != m.config.record_frames, "recording.frames");
    restart_only(config.realtime.cpu_affinity != m.config.realtime.cpu_affinity ||
                     config.realtime.sched_fifo_priority != m.config.realtime.sched_fifo_priority ||
                     config.realtime.lock_memory != m.config.realtime.lock_memory,
                 "realtime");
    if (config.log_level != m.config.log_level) {  // applies at once
      LogLevel level = LogLevel::kInfo;
      if (ParseLogLevel(config.log_level, &level)) SetLogLevel(level);
      LogInfo("reload: logging.level %s", config.log_level.c_str());
    }
    restart_only(config.record_features != m.config.record_features, "recording.features");
    m.brain = std::move(fresh);
    const CellConfig old = m.config;
    m.config = config;
    // What needs a restart keeps its running value.
    m.config.camera = old.camera;
    m.config.trigger = old.trigger;
    m.config.modbus = old.modbus;
    m.config.modbus_enabled = old.modbus_enabled;
    m.config.gpio = old.gpio;
    m.config.realtime = old.realtime;
    m.config.record_frames = old.record_frames;
    m.config.record_features = old.record_features;
    m.ReassignFeatureLogs();
    if (m.job >= static_cast<int>(m.brain.jobs.size())) {
      m.job = 0;
      // The Modbus server's job select register follows (it would read the old index).
      m.state.control.job.store(0, std::memory_order_release);
    }
    m.st.job = static_cast<std::uint16_t>(m.job);
    m.st.job_count = static_cast<std::uint16_t>(m.brain.jobs.size());
    if (m.standing_error == io::ErrorCode::kReloadFailed) m.standing_error = io::ErrorCode::kNone;
    if (m.st.error_code == io::ErrorCode::kReloadFailed) m.SetError(m.standing_error);
    m.Publish();
    ++m.counters.reloads;
    LogInfo("reload: %zu model(s) from %s", m.brain.jobs.size(), config.path.c_str());
    return true;
  }
  ReloadFailed(*error);
  return false;
}

void Cell::ReloadFailed(const std::string& why) {
  Impl& m = *impl_;
  LogWarn("reload failed, keeping the running config: %s", why.c_str());
  m.RaiseStanding(io::ErrorCode::kReloadFailed);
  m.Publish();
}

void Cell::RequestStop() {
  impl_->stop_requested.store(true, std::memory_order_relaxed);
}

bool Cell::Shutdown() {
  Impl& m = *impl_;
  m.stop_requested = true;
  // ONLINE = 0 and READY = 0 first, on GPIO and to every connected PLC: the server goes on
  // answering until two requests per connected client have been served since (a request under
  // way at the change may carry the old image), at most kOfflineLingerMs, so a polling PLC reads
  // the orderly stop before its connection closes.
  m.st.online = false;
  m.st.ready = false;
  if (m.gpio) m.gpio->Set(io::GpioOutput::kReady, false);
  m.Publish();
  if (m.modbus) {
    const io::ModbusStats before = m.modbus->stats();
    const auto until =
        std::chrono::steady_clock::now() + std::chrono::milliseconds(kOfflineLingerMs);
    for (io::ModbusStats now = before;
         now.clients > 0 &&
         now.requests < before.requests + 2 * static_cast<std::uint64_t>(before.clients) &&
         std::chrono::steady_clock::now() < until;
         now = m.modbus->stats())
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    m.modbus->Stop();
  }
  if (m.gpio) m.gpio->Stop();
  const bool stopped = m.StopRecovery(std::chrono::milliseconds(kStopWaitMs));
  if (!stopped) {
    LogWarn(
        "stop: a camera call of the reconnect (camera %s) is still under way after %d ms; "
        "not waiting for it",
        m.setup.camera.uri.c_str(), kStopWaitMs);
  } else if (m.source) {
    m.source->stop();
    m.source->close();
  }
  if (m.recording) {
    m.recorder.close();
    m.recording = false;
  }
  for (std::size_t k = 0; k < m.feature_logs.size(); ++k)
    if (m.feature_logs[k]) {
      Impl::CloseFeatureLog(*m.feature_logs[k], m.feature_paths[k]);
      m.feature_logs[k].reset();
    }
  m.st.online = false;
  m.st.ready = false;
  m.Publish();
  return stopped;
}

const io::CellState& Cell::state() const {
  return impl_->state;
}
io::CellStatus Cell::status() const {
  return impl_->state.status.Load();
}
const CellCounters& Cell::counters() const {
  return impl_->counters;
}
int Cell::modbus_port() const {
  return impl_->modbus ? impl_->modbus->port() : 0;
}
io::ModbusStats Cell::modbus_stats() const {
  return impl_->modbus ? impl_->modbus->stats() : io::ModbusStats{};
}
const CellConfig& Cell::config() const {
  return impl_->config;
}

void Cell::FormatStatus(char* out, std::size_t size) const {
  const Impl& m = *impl_;
  const char* last = m.st.result_code == io::ResultCode::kMatch    ? "match"
                     : m.st.result_code == io::ResultCode::kReject ? "reject"
                     : m.st.result_code == io::ResultCode::kFault  ? "fault"
                                                                   : "none";
  std::snprintf(out, size,
                "%.1f fps, %llu results (%llu match, %llu reject, %llu fault), last %s%s%s", m.fps,
                static_cast<unsigned long long>(m.st.result_id),
                static_cast<unsigned long long>(m.counters.matches),
                static_cast<unsigned long long>(m.counters.rejects),
                static_cast<unsigned long long>(m.counters.faults), last,
                m.st.error ? ", error " : "", m.st.error ? io::ToString(m.st.error_code) : "");
}

}  // namespace tribors::cell
