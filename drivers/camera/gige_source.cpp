#include "drivers/camera/gige_source.hpp"

#include "drivers/camera/gige_frame.hpp"

#include <arv.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <new>
#include <thread>
#include <utility>

#include "drivers/camera/clock.hpp"
#include "drivers/camera/convert.hpp"

namespace tribors::camera {

struct GigeSource::Impl {
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  ArvDevice* device = nullptr;  // borrowed from camera
  gulong lost_handler = 0;
  std::atomic<bool> lost{false};
  std::unique_ptr<std::uint8_t[]> pool;  // buffer_count * payload bytes, allocated in start()
  std::size_t payload = 0;
  std::string device_id;  // what Aravis calls the camera (resolved once, reused to reconnect)

  // Software triggers are sent by their own thread: a GVCP write to a camera that stopped
  // answering waits 5 x 500 ms in Aravis (twice that when the heartbeat holds the channel), and
  // trigger() must not hold the caller's loop that long. Guarded by trigger_mu:
  std::thread trigger_thread;
  std::mutex trigger_mu;
  std::condition_variable trigger_cv;
  ArvCamera* trigger_camera = nullptr;  // = camera while open; the thread's view of it
  bool trigger_pending = false;         // trigger() asked, the thread has not started sending
  bool trigger_busy = false;            // the thread is sending (trigger_camera in use)
  bool trigger_exit = false;
  std::uint64_t trigger_failures = 0;  // failed sends; trigger() reports each once
  char trigger_error[256] = {};        // of the last failed send

  static void OnControlLost(ArvDevice*, gpointer self) {
    static_cast<Impl*>(self)->lost.store(true);
  }

  void TriggerMain() {
    std::unique_lock<std::mutex> lock(trigger_mu);
    for (;;) {
      trigger_cv.wait(lock, [&] { return trigger_exit || trigger_pending; });
      if (trigger_exit) return;
      trigger_pending = false;
      ArvCamera* cam = trigger_camera;
      if (cam == nullptr) continue;
      trigger_busy = true;
      lock.unlock();
      GError* error = nullptr;
      arv_camera_software_trigger(cam, &error);
      lock.lock();
      trigger_busy = false;
      if (error != nullptr) {
        ++trigger_failures;
        std::snprintf(trigger_error, sizeof trigger_error, "%s",
                      error->message ? error->message : "unknown Aravis error");
        g_clear_error(&error);
      }
      trigger_cv.notify_all();  // CloseCamera may be waiting for the send to end
    }
  }
};

namespace {

// Takes a GError: true (and the message copied into `out`) when set.
bool Take(GError*& error, std::string* out) {
  if (error == nullptr) return false;
  if (out) *out = error->message ? error->message : "unknown Aravis error";
  g_clear_error(&error);
  return true;
}

std::string Num(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%g", v);
  return b;
}

// Significant bits of the unpacked mono formats we accept; 0 for anything else.
int MonoBits(ArvPixelFormat f) {
  switch (f) {
    case ARV_PIXEL_FORMAT_MONO_8:
      return 8;
    case ARV_PIXEL_FORMAT_MONO_10:
      return 10;
    case ARV_PIXEL_FORMAT_MONO_12:
      return 12;
    case ARV_PIXEL_FORMAT_MONO_16:
      return 16;
    default:
      return 0;
  }
}

}  // namespace

GigeSource::GigeSource(std::string camera_id, GigeOptions options, std::string uri)
    : id_(std::move(camera_id)), options_(options), impl_(std::make_unique<Impl>()) {
  info_.kind = "gige";
  info_.uri = uri.empty() ? "gige:" + id_ : std::move(uri);
}

GigeSource::~GigeSource() {
  close();
  {
    std::lock_guard<std::mutex> lock(impl_->trigger_mu);
    impl_->trigger_exit = true;
  }
  impl_->trigger_cv.notify_all();
  if (impl_->trigger_thread.joinable()) impl_->trigger_thread.join();
}

int GigeSource::OpenCamera() {
  // Resolve a serial number, IP address or device id to Aravis' device id through discovery.
  std::string device_id;
  arv_update_device_list();
  const unsigned n = arv_get_n_devices();
  for (unsigned i = 0; i < n && device_id.empty(); ++i) {
    const char* did = arv_get_device_id(i);
    const char* serial = arv_get_device_serial_nbr(i);
    const char* address = arv_get_device_address(i);
    const char* physical = arv_get_device_physical_id(i);
    if ((did && id_ == did) || (serial && id_ == serial) || (address && id_ == address) ||
        (physical && id_ == physical))
      device_id = did ? did : id_;
  }
  if (device_id.empty()) device_id = id_;  // let Aravis try (e.g. an IP outside discovery)
  GError* error = nullptr;
  ArvCamera* camera = arv_camera_new(device_id.c_str(), &error);
  std::string message;
  if (Take(error, &message) || camera == nullptr) {
    if (camera) g_object_unref(camera);
    return Fail(-ENODEV, "gige:%s: camera not found or not reachable (%s)", id_.c_str(),
                message.empty() ? "no such device" : message.c_str());
  }
  if (!arv_camera_is_gv_device(camera)) {
    g_object_unref(camera);
    return Fail(-ENOTSUP, "gige:%s: %s is not a GigE Vision camera", id_.c_str(),
                device_id.c_str());
  }
  impl_->camera = camera;
  {
    std::lock_guard<std::mutex> lock(impl_->trigger_mu);
    impl_->trigger_camera = camera;
    impl_->trigger_pending = false;
    reported_trigger_failures_ = impl_->trigger_failures;  // earlier cameras' sends are past
  }
  if (!impl_->trigger_thread.joinable())
    impl_->trigger_thread = std::thread([impl = impl_.get()] { impl->TriggerMain(); });
  impl_->device_id = device_id;
  impl_->device = arv_camera_get_device(camera);
  impl_->lost.store(false);
  impl_->lost_handler = g_signal_connect(impl_->device, "control-lost",
                                         G_CALLBACK(&Impl::OnControlLost), impl_.get());
  const char* model = arv_camera_get_model_name(camera, &error);
  Take(error, nullptr);
  const char* vendor = arv_camera_get_vendor_name(camera, &error);
  Take(error, nullptr);
  const char* serial = arv_camera_get_device_serial_number(camera, &error);
  Take(error, nullptr);
  info_.model =
      std::string(vendor ? vendor : "") + (vendor && model ? " " : "") + (model ? model : "");
  info_.serial = serial ? serial : "";
  gint wmin = 0, wmax = 0, hmin = 0, hmax = 0;
  arv_camera_get_width_bounds(camera, &wmin, &wmax, &error);
  Take(error, nullptr);
  arv_camera_get_height_bounds(camera, &hmin, &hmax, &error);
  Take(error, nullptr);
  info_.native_width = wmax;
  info_.native_height = hmax;
  return 0;
}

void GigeSource::CloseCamera() {
  StopStream();
  {
    // Let a send under way end before the camera object goes (at most Aravis' GVCP timeout).
    std::unique_lock<std::mutex> lock(impl_->trigger_mu);
    impl_->trigger_pending = false;
    impl_->trigger_cv.wait(lock, [&] { return !impl_->trigger_busy; });
    impl_->trigger_camera = nullptr;
  }
  if (impl_->camera != nullptr) {
    if (impl_->lost_handler != 0) g_signal_handler_disconnect(impl_->device, impl_->lost_handler);
    impl_->lost_handler = 0;
    g_object_unref(impl_->camera);
  }
  impl_->camera = nullptr;
  impl_->device = nullptr;
}

int GigeSource::open() {
  if (state_ != SourceState::kClosed) close();
  if (int rc = OpenCamera(); rc != 0) return rc;
  GError* error = nullptr;
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(impl_->camera, &x, &y, &w, &h, &error);
  Take(error, nullptr);
  config_ = StreamConfig{};
  config_.width = w;
  config_.height = h;
  stats_ = SourceStats{};
  reason_[0] = '\0';
  want_running_ = false;
  state_ = SourceState::kOpen;
  return 0;
}

int GigeSource::ApplyConfig(StreamConfig& config, std::vector<std::string>* adjustments) {
  ArvCamera* cam = impl_->camera;
  GError* error = nullptr;
  std::string message;

  // Pixel format: Mono8, else the deepest unpacked mono format offered.
  guint n_formats = 0;
  gint64* formats = arv_camera_dup_available_pixel_formats(cam, &n_formats, &error);
  Take(error, nullptr);
  ArvPixelFormat chosen = 0;
  const ArvPixelFormat preference[] = {ARV_PIXEL_FORMAT_MONO_8, ARV_PIXEL_FORMAT_MONO_16,
                                       ARV_PIXEL_FORMAT_MONO_12, ARV_PIXEL_FORMAT_MONO_10};
  const ArvPixelFormat* begin = preference;
  if (config.pixel_format == PixelFormat::kGrey16) begin = preference + 1;  // deepest first
  for (const ArvPixelFormat* p = begin; p != preference + 4 && chosen == 0; ++p)
    for (guint i = 0; i < n_formats; ++i)
      if (static_cast<ArvPixelFormat>(formats[i]) == *p) chosen = *p;
  if (options_.camera_format != GigeFormat::kAuto) {
    const ArvPixelFormat forced[] = {0, ARV_PIXEL_FORMAT_MONO_8, ARV_PIXEL_FORMAT_MONO_10,
                                     ARV_PIXEL_FORMAT_MONO_12, ARV_PIXEL_FORMAT_MONO_16};
    const ArvPixelFormat want = forced[static_cast<int>(options_.camera_format)];
    chosen = 0;
    for (guint i = 0; i < n_formats; ++i)
      if (static_cast<ArvPixelFormat>(formats[i]) == want) chosen = want;
    if (chosen == 0) {
      g_free(formats);
      return Fail(-ENOTSUP, "gige:%s: the camera does not offer pixel format 0x%08x (Mono%d)",
                  id_.c_str(), static_cast<unsigned>(want), MonoBits(want));
    }
  }
  if (chosen == 0 && config.pixel_format == PixelFormat::kGrey16)
    for (guint i = 0; i < n_formats; ++i)
      if (static_cast<ArvPixelFormat>(formats[i]) == ARV_PIXEL_FORMAT_MONO_8)
        chosen = ARV_PIXEL_FORMAT_MONO_8;
  g_free(formats);
  if (chosen == 0)
    return Fail(-ENOTSUP, "gige:%s: the camera offers no Mono8/10/12/16 pixel format", id_.c_str());
  arv_camera_set_pixel_format(cam, chosen, &error);
  if (Take(error, &message))
    return Fail(-EIO, "gige:%s: cannot set pixel format: %s", id_.c_str(), message.c_str());
  arv_format_ = chosen;
  significant_bits_ = MonoBits(chosen);
  if (config.pixel_format == PixelFormat::kGrey16 && chosen == ARV_PIXEL_FORMAT_MONO_8) {
    ReportAdjustment(adjustments, "pixel_format", "grey16", "grey8 (camera has Mono8 only)");
    config.pixel_format = PixelFormat::kGrey8;
  }

  // Region from the origin.
  gint wmin = 1, wmax = 0, hmin = 1, hmax = 0;
  arv_camera_get_width_bounds(cam, &wmin, &wmax, &error);
  Take(error, nullptr);
  arv_camera_get_height_bounds(cam, &hmin, &hmax, &error);
  Take(error, nullptr);
  const int want_w = config.width > 0 ? config.width : wmax;
  const int want_h = config.height > 0 ? config.height : hmax;
  const int w = std::clamp(want_w, wmin, std::max(wmin, wmax));
  const int h = std::clamp(want_h, hmin, std::max(hmin, hmax));
  arv_camera_set_region(cam, 0, 0, w, h, &error);
  if (Take(error, &message))
    return Fail(-EIO, "gige:%s: cannot set region %dx%d: %s", id_.c_str(), w, h, message.c_str());
  gint rx = 0, ry = 0, rw = 0, rh = 0;
  arv_camera_get_region(cam, &rx, &ry, &rw, &rh, &error);
  Take(error, nullptr);
  if (config.width > 0 && rw != config.width)
    ReportAdjustment(adjustments, "width", std::to_string(config.width),
                     std::to_string(rw) + " (camera)");
  if (config.height > 0 && rh != config.height)
    ReportAdjustment(adjustments, "height", std::to_string(config.height),
                     std::to_string(rh) + " (camera)");
  config.width = rw;
  config.height = rh;

  // Trigger.
  switch (config.trigger) {
    case TriggerMode::kFreeRun:
      arv_camera_clear_triggers(cam, &error);
      Take(error, nullptr);  // cameras without trigger features are free-running
      break;
    case TriggerMode::kSoftware:
      if (!arv_camera_is_software_trigger_supported(cam, &error)) {
        Take(error, nullptr);
        return Fail(-ENOTSUP, "gige:%s: the camera has no software trigger", id_.c_str());
      }
      arv_camera_set_trigger(cam, "Software", &error);
      if (Take(error, &message))
        return Fail(-EIO, "gige:%s: cannot set software trigger: %s", id_.c_str(), message.c_str());
      break;
    case TriggerMode::kHardware: {
      char line[16];
      std::snprintf(line, sizeof(line), "Line%d", config.trigger_line);
      arv_camera_set_trigger(cam, line, &error);
      if (Take(error, &message))
        return Fail(-ENOTSUP, "gige:%s: cannot trigger on %s: %s", id_.c_str(), line,
                    message.c_str());
      break;
    }
  }

  // Frame rate (free run only; triggered cameras follow their trigger).
  if (config.frame_rate_hz > 0.0 && config.trigger == TriggerMode::kFreeRun) {
    if (arv_camera_is_frame_rate_available(cam, &error)) {
      double lo = 0, hi = 0;
      arv_camera_get_frame_rate_bounds(cam, &lo, &hi, &error);
      Take(error, nullptr);
      const double r = hi > lo ? std::clamp(config.frame_rate_hz, lo, hi) : config.frame_rate_hz;
      arv_camera_set_frame_rate(cam, r, &error);
      Take(error, nullptr);
      const double got = arv_camera_get_frame_rate(cam, &error);
      Take(error, nullptr);
      if (std::fabs(got - config.frame_rate_hz) > 1e-3 * config.frame_rate_hz)
        ReportAdjustment(adjustments, "frame_rate_hz", Num(config.frame_rate_hz),
                         Num(got) + " (camera)");
      config.frame_rate_hz = got;
    } else {
      Take(error, nullptr);
      ReportAdjustment(adjustments, "frame_rate_hz", Num(config.frame_rate_hz),
                       "the camera's rate (no control)");
      config.frame_rate_hz = 0.0;
    }
  }

  // Exposure and gain, clamped to the camera's bounds.
  if (config.exposure_us >= 0.0) {
    if (arv_camera_is_exposure_auto_available(cam, &error)) {
      arv_camera_set_exposure_time_auto(cam, ARV_AUTO_OFF, &error);
    }
    Take(error, nullptr);
    double lo = 0, hi = 0;
    arv_camera_get_exposure_time_bounds(cam, &lo, &hi, &error);
    Take(error, nullptr);
    const double e = hi > lo ? std::clamp(config.exposure_us, lo, hi) : config.exposure_us;
    arv_camera_set_exposure_time(cam, e, &error);
    if (Take(error, &message)) {
      ReportAdjustment(adjustments, "exposure_us", Num(config.exposure_us),
                       "unchanged (" + message + ")");
      config.exposure_us = -1.0;
    } else {
      const double got = arv_camera_get_exposure_time(cam, &error);
      Take(error, nullptr);
      if (std::fabs(got - config.exposure_us) > 1e-3 * std::max(1.0, config.exposure_us))
        ReportAdjustment(adjustments, "exposure_us", Num(config.exposure_us),
                         Num(got) + " (camera)");
      config.exposure_us = got;
    }
  }
  if (config.gain_db >= 0.0) {
    if (arv_camera_is_gain_auto_available(cam, &error))
      arv_camera_set_gain_auto(cam, ARV_AUTO_OFF, &error);
    Take(error, nullptr);
    double lo = 0, hi = 0;
    arv_camera_get_gain_bounds(cam, &lo, &hi, &error);
    Take(error, nullptr);
    const double g = hi > lo ? std::clamp(config.gain_db, lo, hi) : config.gain_db;
    arv_camera_set_gain(cam, g, &error);
    if (Take(error, &message)) {
      ReportAdjustment(adjustments, "gain_db", Num(config.gain_db), "unchanged (" + message + ")");
      config.gain_db = -1.0;
    } else {
      const double got = arv_camera_get_gain(cam, &error);
      Take(error, nullptr);
      if (std::fabs(got - config.gain_db) > 1e-3 * std::max(1.0, config.gain_db))
        ReportAdjustment(adjustments, "gain_db", Num(config.gain_db), Num(got) + " (camera)");
      config.gain_db = got;
    }
  }

  // GVSP packet size.
  if (options_.packet_size > 0) {
    arv_camera_gv_set_packet_size(cam, options_.packet_size, &error);
    if (Take(error, &message))
      ReportAdjustment(adjustments, "packet_size", std::to_string(options_.packet_size),
                       "the camera's (" + message + ")");
  } else {
    arv_camera_gv_auto_packet_size(cam, &error);
    Take(error, nullptr);
  }
  packet_size_ = static_cast<int>(arv_camera_gv_get_packet_size(cam, &error));
  Take(error, nullptr);
  if (options_.packet_size > 0 && packet_size_ != options_.packet_size)
    ReportAdjustment(adjustments, "packet_size", std::to_string(options_.packet_size),
                     std::to_string(packet_size_) + " (camera)");
  return 0;
}

int GigeSource::configure(StreamConfig& config, std::vector<std::string>* adjustments) {
  if (int rc = BeginConfigure(config); rc != 0) return rc;
  if (int rc = ApplyConfig(config, adjustments); rc != 0) return rc;
  config_ = config;
  state_ = SourceState::kConfigured;
  return 0;
}

int GigeSource::StartStream() {
  ArvCamera* cam = impl_->camera;
  GError* error = nullptr;
  std::string message;
  const guint payload = arv_camera_get_payload(cam, &error);
  if (Take(error, &message) || payload == 0)
    return Fail(-EIO, "gige:%s: cannot read the payload size: %s", id_.c_str(), message.c_str());
  // The buffer pool is buffer_count payloads: a payload size far beyond the configured frame (a
  // camera's bad PayloadSize) would be a huge allocation, and a bad_alloc on the reconnect
  // thread ends the service. Chunk data and padding add little to a frame.
  const std::size_t frame = CameraFrameBytes();
  if (payload < frame || payload > 4 * frame + (std::size_t{1} << 20))
    return Fail(-EINVAL, "gige:%s: payload size %u bytes does not fit a %dx%d frame of %zu bytes",
                id_.c_str(), payload, config_.width, config_.height, frame);
  ArvStream* stream = arv_camera_create_stream(cam, nullptr, nullptr, &error);
  if (Take(error, &message) || stream == nullptr) {
    if (stream) g_object_unref(stream);
    return Fail(-EIO, "gige:%s: cannot create the stream: %s", id_.c_str(), message.c_str());
  }
  if (ARV_IS_GV_STREAM(stream)) {
    g_object_set(stream, "packet-resend",
                 options_.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS
                                        : ARV_GV_STREAM_PACKET_RESEND_NEVER,
                 "packet-timeout", static_cast<guint>(options_.packet_timeout_ms) * 1000u,
                 "frame-retention", static_cast<guint>(options_.frame_retention_ms) * 1000u,
                 nullptr);
  }
  impl_->stream = stream;
  impl_->payload = payload;
  const std::size_t count = static_cast<std::size_t>(config_.buffer_count);
  impl_->pool.reset(new (std::nothrow) std::uint8_t[count * payload]);
  if (!impl_->pool) {
    g_object_unref(stream);
    impl_->stream = nullptr;
    return Fail(-ENOMEM, "gige:%s: no memory for %zu buffers of %u bytes", id_.c_str(), count,
                payload);
  }
  for (std::size_t i = 0; i < count; ++i)
    arv_stream_push_buffer(
        stream, arv_buffer_new_full(payload, impl_->pool.get() + i * payload, nullptr, nullptr));
  arv_camera_set_acquisition_mode(cam, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
  Take(error, nullptr);
  arv_camera_start_acquisition(cam, &error);
  if (Take(error, &message)) {
    StopStream();
    return Fail(-EIO, "gige:%s: cannot start acquisition: %s", id_.c_str(), message.c_str());
  }
  return 0;
}

void GigeSource::StopStream() {
  if (impl_->stream == nullptr) return;
  GError* error = nullptr;
  // A camera that stopped answering heartbeats would not answer AcquisitionStop either: Aravis
  // waits 5 x 500 ms for it. Tear the stream down locally; the reopen configures it afresh.
  if (impl_->camera && !impl_->lost.load()) {
    arv_camera_stop_acquisition(impl_->camera, &error);
    Take(error, nullptr);
  }
  g_object_unref(impl_->stream);  // frees the ArvBuffer objects; their memory is ours
  impl_->stream = nullptr;
  impl_->pool.reset();
}

int GigeSource::start() {
  if (state_ == SourceState::kOpen) {
    StreamConfig c = config_;
    if (int rc = configure(c, nullptr); rc != 0) return rc;
  }
  if (state_ != SourceState::kConfigured)
    return Fail(-EPIPE, "start() needs a configured source (state %s)", SourceStateName(state_));
  if (int rc = StartStream(); rc != 0) return rc;
  sequence_ = 0;
  want_running_ = true;
  state_ = SourceState::kRunning;
  return 0;
}

int GigeSource::TryReconnect(int timeout_ms) {
  const std::int64_t now = MonotonicNs();
  if (now < next_attempt_ns_) {
    const std::int64_t wait_end =
        std::min<std::int64_t>(next_attempt_ns_, now + std::int64_t{timeout_ms} * 1000000);
    SleepUntilNs(wait_end);
    if (MonotonicNs() < next_attempt_ns_)
      return Fail(-ENODEV, "gige:%s: camera lost; reconnect attempt %" PRIu64 " in %" PRId64 " ms",
                  id_.c_str(), attempts_ + 1, (next_attempt_ns_ - MonotonicNs()) / 1000000);
  }
  ++attempts_;
  CloseCamera();
  int rc = OpenCamera();
  if (rc == 0) {
    StreamConfig c = config_;
    rc = ApplyConfig(c, nullptr);
    if (rc == 0) rc = StartStream();
  }
  if (rc != 0) {
    CloseCamera();
    backoff_ms_ = std::min(options_.reconnect_max_ms, std::max(1, backoff_ms_) * 2);
    next_attempt_ns_ = MonotonicNs() + std::int64_t{backoff_ms_} * 1000000;
    char why[sizeof(reason_)];
    std::snprintf(why, sizeof(why), "%s", reason_);
    return Fatal(-ENODEV, "gige:%s: reconnect attempt %" PRIu64 " failed (%s); next in %d ms",
                 id_.c_str(), attempts_, why, backoff_ms_);
  }
  ++stats_.reconnects;
  attempts_ = 0;
  backoff_ms_ = options_.reconnect_initial_ms;
  state_ = SourceState::kRunning;
  return 0;
}

int GigeSource::grab(FrameSlot& slot, int timeout_ms) {
  if (state_ == SourceState::kError && want_running_) {
    if (int rc = TryReconnect(timeout_ms); rc != 0) return rc;
  }
  if (state_ != SourceState::kRunning)
    return Fail(-EPIPE, "grab() needs a running source (state %s)", SourceStateName(state_));
  if (!PrepareSlot(slot))
    return Fail(-ENOSPC, "slot of %zu bytes is smaller than a %zu-byte frame", slot.capacity,
                frame_bytes());
  const std::int64_t deadline = MonotonicNs() + static_cast<std::int64_t>(timeout_ms) * 1000000LL;
  for (;;) {
    if (impl_->lost.load()) {
      // No teardown here: releasing the stream writes to the vanished camera (seconds in
      // Aravis). close() or the reconnect does it.
      backoff_ms_ = options_.reconnect_initial_ms;
      next_attempt_ns_ = MonotonicNs() + std::int64_t{backoff_ms_} * 1000000;
      attempts_ = 0;
      return Fatal(-ENODEV, "gige:%s: control lost (camera stopped answering heartbeats)",
                   id_.c_str());
    }
    const std::int64_t left_ns = deadline - MonotonicNs();
    // Wake up at least every 100 ms to notice a lost control channel. Past the deadline (at
    // once for timeout 0) a buffer that is already queued is still taken.
    const guint64 wait_us = static_cast<guint64>(std::min<std::int64_t>(left_ns / 1000, 100000));
    ArvBuffer* buffer =
        left_ns > 0 ? arv_stream_timeout_pop_buffer(impl_->stream, wait_us > 0 ? wait_us : 1)
                    : arv_stream_try_pop_buffer(impl_->stream);
    if (buffer == nullptr) {
      if (left_ns > 0) continue;
      ++stats_.timeouts;
      return Fail(-ETIMEDOUT, "gige:%s: no complete frame within %d ms", id_.c_str(), timeout_ms);
    }
    GigeBufferInfo info;
    const ArvBufferStatus status = arv_buffer_get_status(buffer);
    info.complete = status == ARV_BUFFER_STATUS_SUCCESS;
    info.larger_than_buffer = status == ARV_BUFFER_STATUS_SIZE_MISMATCH;
    info.buffer_size = impl_->payload;
    info.payload_type = static_cast<int>(arv_buffer_get_payload_type(buffer));
    std::size_t size = 0;
    const std::uint8_t* data = nullptr;
    if (info.complete) {
      info.width = arv_buffer_get_image_width(buffer);
      info.height = arv_buffer_get_image_height(buffer);
      info.pixel_format = static_cast<std::uint32_t>(arv_buffer_get_image_pixel_format(buffer));
      gint x_padding = 0, y_padding = 0;
      arv_buffer_get_image_padding(buffer, &x_padding, &y_padding);
      info.x_padding = x_padding;
      data = static_cast<const std::uint8_t*>(arv_buffer_get_image_data(buffer, &size));
      info.size = size;
      info.has_data = data != nullptr;
    }
    const GigeExpectedFrame expected{config_.width, config_.height, arv_format_,
                                     CameraBytesPerPixel()};
    std::ptrdiff_t stride = 0;
    const GigeFrameVerdict verdict = CheckGigeFrame(info, expected, &stride);
    if (verdict == GigeFrameVerdict::kIncomplete) {
      ++stats_.dropped;
      arv_stream_push_buffer(impl_->stream, buffer);
      continue;
    }
    if (verdict != GigeFrameVerdict::kUse) {
      // A whole buffer that is not the configured frame: each one would be the same, so say why
      // rather than wait for a frame that never comes.
      const guint64 frame_id = arv_buffer_get_frame_id(buffer);
      arv_stream_push_buffer(impl_->stream, buffer);
      ++stats_.bad;
      return Fail(-EBADMSG, "gige:%s: frame %" PRIu64 ": %s", id_.c_str(),
                  static_cast<std::uint64_t>(frame_id),
                  DescribeGigeFrame(verdict, info, expected).c_str());
    }
    const int w = config_.width, h = config_.height;
    if (significant_bits_ == 8) {
      if (config_.pixel_format == PixelFormat::kGrey8)
        CopyGrey8(data, stride, w, h, slot.data, slot.stride);
      else
        Grey8ToGrey16(data, stride, w, h, slot.data, slot.stride);
    } else if (config_.pixel_format == PixelFormat::kGrey8) {
      Grey16ToGrey8(data, stride, w, h, significant_bits_, slot.data, slot.stride);
    } else {  // MSB-align into Grey16
      Grey16ToGrey16Msb(data, stride, w, h, significant_bits_, slot.data, slot.stride);
    }
    slot.frame_id = arv_buffer_get_frame_id(buffer);
    const guint64 ts = arv_buffer_get_timestamp(buffer);
    slot.timestamp_ns =
        static_cast<std::int64_t>(ts != 0 ? ts : arv_buffer_get_system_timestamp(buffer));
    slot.sequence = sequence_++;
    arv_stream_push_buffer(impl_->stream, buffer);
    ++stats_.delivered;
    return 0;
  }
}

int GigeSource::trigger() {
  if (state_ != SourceState::kRunning || config_.trigger != TriggerMode::kSoftware)
    return Fail(-EPIPE, "trigger() needs a running source in software trigger mode");
  if (impl_->lost.load())  // no GVCP command to a camera that is gone
    return Fail(-ENODEV, "gige:%s: control lost (camera stopped answering heartbeats)",
                id_.c_str());
  // Queued for the trigger thread; what comes back is the outcome of earlier sends.
  std::lock_guard<std::mutex> lock(impl_->trigger_mu);
  if (impl_->trigger_busy || impl_->trigger_pending)
    return Fail(-EBUSY, "gige:%s: software trigger: the previous one is still unanswered",
                id_.c_str());
  impl_->trigger_pending = true;
  impl_->trigger_cv.notify_all();
  if (impl_->trigger_failures != reported_trigger_failures_) {
    reported_trigger_failures_ = impl_->trigger_failures;
    return Fail(-EIO, "gige:%s: software trigger: %s", id_.c_str(), impl_->trigger_error);
  }
  return 0;
}

void GigeSource::stream_statistics(std::uint64_t* completed, std::uint64_t* failures,
                                   std::uint64_t* underruns, std::uint64_t* resent_packets,
                                   std::uint64_t* missing_packets) const {
  guint64 c = 0, f = 0, u = 0, r = 0, m = 0;
  if (impl_->stream != nullptr) {
    arv_stream_get_statistics(impl_->stream, &c, &f, &u);
    if (ARV_IS_GV_STREAM(impl_->stream))
      arv_gv_stream_get_statistics(ARV_GV_STREAM(impl_->stream), &r, &m);
  }
  if (completed) *completed = c;
  if (failures) *failures = f;
  if (underruns) *underruns = u;
  if (resent_packets) *resent_packets = r;
  if (missing_packets) *missing_packets = m;
}

int GigeSource::stop() {
  StopStream();
  want_running_ = false;
  if (state_ == SourceState::kRunning || state_ == SourceState::kEnded)
    state_ = SourceState::kConfigured;
  return 0;
}

void GigeSource::close() {
  want_running_ = false;
  CloseCamera();
  state_ = SourceState::kClosed;
}

}  // namespace tribors::camera
