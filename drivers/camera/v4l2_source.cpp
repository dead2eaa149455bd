#include "drivers/camera/v4l2_source.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <utility>

#include "drivers/camera/convert.hpp"

namespace tribors::camera {
namespace {

std::string FourccName(std::uint32_t f) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i)
    s[i] = static_cast<char>((f >> (8 * i)) & 0xFFu);
  return s;
}

}  // namespace

V4l2Source::V4l2Source(std::string device, V4l2Options options, std::string uri)
    : device_(std::move(device)), options_(options) {
  info_.kind = "v4l2";
  info_.uri = uri.empty() ? "v4l2:" + device_ : std::move(uri);
}

V4l2Source::~V4l2Source() {
  close();
}

bool V4l2Source::IsVivid(const std::string& device) {
  const int fd = ::open(device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return false;
  v4l2_capability cap{};
  const bool vivid = ::ioctl(fd, VIDIOC_QUERYCAP, &cap) == 0 &&
                     std::strncmp(reinterpret_cast<const char*>(cap.driver), "vivid", 5) == 0;
  ::close(fd);
  return vivid;
}

int V4l2Source::Xioctl(unsigned long request, void* arg) {
  int rc;
  do {
    rc = ::ioctl(fd_, request, arg);
  } while (rc == -1 && errno == EINTR);
  return rc == -1 ? -errno : 0;
}

int V4l2Source::DeviceError(const char* what, int e) {
  if (e == ENODEV || e == ENXIO || e == EIO)
    return Fatal(-ENODEV, "%s: %s: device lost (%s); close() and open() to recover",
                 device_.c_str(), what, std::strerror(e));
  return Fatal(-e, "%s: %s: %s", device_.c_str(), what, std::strerror(e));
}

int V4l2Source::open() {
  if (state_ != SourceState::kClosed) close();
  fd_ = ::open(device_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) return Fail(-errno, "%s: cannot open: %s", device_.c_str(), std::strerror(errno));
  v4l2_capability cap{};
  if (int rc = Xioctl(VIDIOC_QUERYCAP, &cap); rc != 0) {
    ::close(fd_);
    fd_ = -1;
    return Fail(rc, "%s: VIDIOC_QUERYCAP: %s (not a V4L2 device?)", device_.c_str(),
                std::strerror(-rc));
  }
  const std::uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING)) {
    ::close(fd_);
    fd_ = -1;
    return Fail(-ENOTSUP, "%s: not a streaming video capture device", device_.c_str());
  }
  info_.model = reinterpret_cast<const char*>(cap.card);
  info_.serial = reinterpret_cast<const char*>(cap.bus_info);
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (Xioctl(VIDIOC_G_FMT, &fmt) == 0) {
    info_.native_width = static_cast<int>(fmt.fmt.pix.width);
    info_.native_height = static_cast<int>(fmt.fmt.pix.height);
  }
  config_ = StreamConfig{};
  config_.width = info_.native_width;
  config_.height = info_.native_height;
  stats_ = SourceStats{};
  reason_[0] = '\0';
  state_ = SourceState::kOpen;
  return 0;
}

int V4l2Source::configure(StreamConfig& config, std::vector<std::string>* adjustments) {
  if (int rc = BeginConfigure(config); rc != 0) return rc;

  // Formats the device offers, in our order of preference.
  bool has_grey = false, has_y16 = false, has_yuyv = false;
  for (std::uint32_t i = 0;; ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(VIDIOC_ENUM_FMT, &d) != 0) break;
    has_grey = has_grey || d.pixelformat == V4L2_PIX_FMT_GREY;
    has_y16 = has_y16 || d.pixelformat == V4L2_PIX_FMT_Y16;
    has_yuyv = has_yuyv || d.pixelformat == V4L2_PIX_FMT_YUYV;
  }
  std::uint32_t want = 0;
  switch (options_.format) {
    case V4l2Format::kGrey:
      want = has_grey ? V4L2_PIX_FMT_GREY : 0;
      break;
    case V4l2Format::kY16:
      want = has_y16 ? V4L2_PIX_FMT_Y16 : 0;
      break;
    case V4l2Format::kYuyv:
      want = has_yuyv ? V4L2_PIX_FMT_YUYV : 0;
      break;
    case V4l2Format::kAuto:
      want = has_grey   ? V4L2_PIX_FMT_GREY
             : has_y16  ? V4L2_PIX_FMT_Y16
             : has_yuyv ? V4L2_PIX_FMT_YUYV
                        : 0;
      break;
  }
  if (want == 0)
    return Fail(-ENOTSUP, "%s: the device offers none of the requested formats (GREY, Y16, YUYV)",
                device_.c_str());

  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (int rc = Xioctl(VIDIOC_G_FMT, &fmt); rc != 0) return DeviceError("VIDIOC_G_FMT", -rc);
  if (config.width > 0) fmt.fmt.pix.width = static_cast<std::uint32_t>(config.width);
  if (config.height > 0) fmt.fmt.pix.height = static_cast<std::uint32_t>(config.height);
  fmt.fmt.pix.pixelformat = want;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (int rc = Xioctl(VIDIOC_S_FMT, &fmt); rc != 0) {
    if (rc == -EBUSY) return Fail(rc, "%s: VIDIOC_S_FMT: device busy", device_.c_str());
    return DeviceError("VIDIOC_S_FMT", -rc);
  }
  if (fmt.fmt.pix.pixelformat != want)
    return Fail(-ENOTSUP, "%s: driver replaced format %s by %s", device_.c_str(),
                FourccName(want).c_str(), FourccName(fmt.fmt.pix.pixelformat).c_str());
  if (config.width > 0 && static_cast<int>(fmt.fmt.pix.width) != config.width)
    ReportAdjustment(adjustments, "width", std::to_string(config.width),
                     std::to_string(fmt.fmt.pix.width) + " (driver)");
  if (config.height > 0 && static_cast<int>(fmt.fmt.pix.height) != config.height)
    ReportAdjustment(adjustments, "height", std::to_string(config.height),
                     std::to_string(fmt.fmt.pix.height) + " (driver)");
  config.width = static_cast<int>(fmt.fmt.pix.width);
  config.height = static_cast<int>(fmt.fmt.pix.height);
  fourcc_ = fmt.fmt.pix.pixelformat;
  const std::uint32_t bpp = fourcc_ == V4L2_PIX_FMT_GREY ? 1 : 2;
  bytes_per_line_ = fmt.fmt.pix.bytesperline ? fmt.fmt.pix.bytesperline : fmt.fmt.pix.width * bpp;
  image_bytes_ =
      fmt.fmt.pix.sizeimage ? fmt.fmt.pix.sizeimage : bytes_per_line_ * fmt.fmt.pix.height;
  frame_min_bytes_ = ImageBytes(bytes_per_line_, static_cast<int>(fmt.fmt.pix.width),
                                static_cast<int>(fmt.fmt.pix.height), static_cast<int>(bpp));
  if (bytes_per_line_ < fmt.fmt.pix.width * bpp)
    return Fail(-EINVAL, "%s: driver reports %u bytes per line for %u pixels of %u bytes",
                device_.c_str(), bytes_per_line_, fmt.fmt.pix.width, bpp);
  if (config.pixel_format == PixelFormat::kGrey16 && fourcc_ != V4L2_PIX_FMT_Y16) {
    ReportAdjustment(adjustments, "pixel_format", "grey16",
                     "grey8 (device format " + FourccName(fourcc_) + ")");
    config.pixel_format = PixelFormat::kGrey8;
  }

  // Frame rate.
  if (config.frame_rate_hz > 0.0) {
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator =
        static_cast<std::uint32_t>(std::lround(config.frame_rate_hz * 1000.0));
    if (Xioctl(VIDIOC_S_PARM, &parm) == 0 && parm.parm.capture.timeperframe.numerator > 0) {
      const double got = static_cast<double>(parm.parm.capture.timeperframe.denominator) /
                         parm.parm.capture.timeperframe.numerator;
      if (std::fabs(got - config.frame_rate_hz) > 1e-3 * config.frame_rate_hz)
        ReportAdjustment(adjustments, "frame_rate_hz", FormatValue(config.frame_rate_hz),
                         FormatValue(got) + " (driver)");
      config.frame_rate_hz = got;
    } else {
      ReportAdjustment(adjustments, "frame_rate_hz", FormatValue(config.frame_rate_hz),
                       "the device's rate (VIDIOC_S_PARM not supported)");
      config.frame_rate_hz = 0.0;
    }
  }

  // Exposure: manual mode, then the absolute time in 100 us units.
  if (config.exposure_us >= 0.0) {
    v4l2_control c{V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL};
    Xioctl(VIDIOC_S_CTRL, &c);
    v4l2_queryctrl q{};
    q.id = V4L2_CID_EXPOSURE_ABSOLUTE;
    if (Xioctl(VIDIOC_QUERYCTRL, &q) == 0 && !(q.flags & V4L2_CTRL_FLAG_DISABLED)) {
      long units = std::lround(config.exposure_us / 100.0);
      const long clamped = units < q.minimum ? q.minimum : (units > q.maximum ? q.maximum : units);
      v4l2_control e{V4L2_CID_EXPOSURE_ABSOLUTE, static_cast<std::int32_t>(clamped)};
      if (Xioctl(VIDIOC_S_CTRL, &e) == 0) {
        if (clamped != units)
          ReportAdjustment(adjustments, "exposure_us", FormatValue(config.exposure_us),
                           FormatValue(clamped * 100.0) + " (device range)");
        config.exposure_us = clamped * 100.0;
      } else {
        ReportAdjustment(adjustments, "exposure_us", FormatValue(config.exposure_us),
                         "unchanged (control rejected)");
        config.exposure_us = -1.0;
      }
    } else {
      ReportAdjustment(adjustments, "exposure_us", FormatValue(config.exposure_us),
                       "unchanged (no exposure control)");
      config.exposure_us = -1.0;
    }
  }
  if (config.gain_db >= 0.0) {
    v4l2_queryctrl q{};
    q.id = V4L2_CID_GAIN;
    if (Xioctl(VIDIOC_QUERYCTRL, &q) == 0 && !(q.flags & V4L2_CTRL_FLAG_DISABLED)) {
      const long raw = std::lround(config.gain_db);
      const long clamped = raw < q.minimum ? q.minimum : (raw > q.maximum ? q.maximum : raw);
      v4l2_control g{V4L2_CID_GAIN, static_cast<std::int32_t>(clamped)};
      if (Xioctl(VIDIOC_S_CTRL, &g) == 0) {
        if (clamped != raw)
          ReportAdjustment(adjustments, "gain_db", FormatValue(config.gain_db),
                           std::to_string(clamped) + " (device range, raw units)");
        config.gain_db = static_cast<double>(clamped);
      } else {
        config.gain_db = -1.0;
      }
    } else {
      ReportAdjustment(adjustments, "gain_db", FormatValue(config.gain_db),
                       "unchanged (no gain control)");
      config.gain_db = -1.0;
    }
  }
  if (config.trigger != TriggerMode::kFreeRun) {
    ReportAdjustment(adjustments, "trigger", TriggerModeName(config.trigger),
                     "free-run (V4L2 has no trigger control)");
    config.trigger = TriggerMode::kFreeRun;
  }
  config_ = config;
  state_ = SourceState::kConfigured;
  return 0;
}

void V4l2Source::ReleaseBuffers() {
  for (Buffer& b : buffers_)
    if (b.start != nullptr && b.start != MAP_FAILED) ::munmap(b.start, b.length);
  buffers_.clear();
  if (fd_ >= 0) {
    v4l2_requestbuffers req{};
    req.count = 0;
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    Xioctl(VIDIOC_REQBUFS, &req);
  }
}

int V4l2Source::start() {
  if (state_ == SourceState::kOpen) {
    StreamConfig c = config_;
    if (int rc = configure(c, nullptr); rc != 0) return rc;
  }
  if (state_ != SourceState::kConfigured)
    return Fail(-EPIPE, "start() needs a configured source (state %s)", SourceStateName(state_));
  v4l2_requestbuffers req{};
  req.count = static_cast<std::uint32_t>(config_.buffer_count);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (int rc = Xioctl(VIDIOC_REQBUFS, &req); rc != 0) return DeviceError("VIDIOC_REQBUFS", -rc);
  if (req.count < 2)
    return Fail(-ENOMEM, "%s: driver granted only %u buffers", device_.c_str(), req.count);
  buffers_.assign(req.count, Buffer{});
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (int rc = Xioctl(VIDIOC_QUERYBUF, &b); rc != 0) {
      ReleaseBuffers();
      return DeviceError("VIDIOC_QUERYBUF", -rc);
    }
    if (b.length < frame_min_bytes_) {
      ReleaseBuffers();
      return Fail(-EINVAL, "%s: driver buffer %u holds %u bytes, a frame needs %llu",
                  device_.c_str(), i, b.length, static_cast<unsigned long long>(frame_min_bytes_));
    }
    void* p = ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
    if (p == MAP_FAILED) {
      const int e = errno;
      ReleaseBuffers();
      return DeviceError("mmap", e);
    }
    buffers_[i] = Buffer{p, b.length};
    if (int rc = Xioctl(VIDIOC_QBUF, &b); rc != 0) {
      ReleaseBuffers();
      return DeviceError("VIDIOC_QBUF", -rc);
    }
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (int rc = Xioctl(VIDIOC_STREAMON, &type); rc != 0) {
    ReleaseBuffers();
    return DeviceError("VIDIOC_STREAMON", -rc);
  }
  streaming_ = true;
  sequence_ = 0;
  io_errors_in_a_row_ = 0;
  state_ = SourceState::kRunning;
  return 0;
}

int V4l2Source::grab(FrameSlot& slot, int timeout_ms) {
  if (state_ != SourceState::kRunning)
    return Fail(state_ == SourceState::kError ? -ENODEV : -EPIPE,
                "grab() needs a running source (state %s)", SourceStateName(state_));
  if (!PrepareSlot(slot))
    return Fail(-ENOSPC, "slot of %zu bytes is smaller than a %zu-byte frame", slot.capacity,
                frame_bytes());
  pollfd p{fd_, POLLIN, 0};
  int n;
  do {
    n = ::poll(&p, 1, timeout_ms);
  } while (n < 0 && errno == EINTR);
  if (n < 0) return DeviceError("poll", errno);
  if (n == 0) {
    ++stats_.timeouts;
    return Fail(-ETIMEDOUT, "%s: no frame within %d ms", device_.c_str(), timeout_ms);
  }
  if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) {
    // After an unplug the node reports POLLERR; DQBUF then says ENODEV. Let DQBUF tell.
  }
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  if (int rc = Xioctl(VIDIOC_DQBUF, &b); rc != 0) {
    if (rc == -EAGAIN) {
      ++stats_.timeouts;
      return Fail(-ETIMEDOUT, "%s: no frame within %d ms", device_.c_str(), timeout_ms);
    }
    // EIO can be temporary (signal loss; the V4L2 spec), and the driver may have dequeued a
    // buffer without saying which: the stream is restarted, which queues every buffer again.
    // Only kMaxIoErrorsInARow of them in a row, or a restart that fails, is a lost device.
    if (rc == -EIO && ++io_errors_in_a_row_ <= kMaxIoErrorsInARow) {
      if (int r = RestartStreaming(); r != 0) return r;
      ++stats_.bad;
      return Fail(-EBADMSG, "%s: VIDIOC_DQBUF: %s (%d in a row); stream restarted", device_.c_str(),
                  std::strerror(EIO), io_errors_in_a_row_);
    }
    return DeviceError("VIDIOC_DQBUF", -rc);
  }
  io_errors_in_a_row_ = 0;
  // A frame short of its last row's pixels is not whole (the row would keep an older frame's).
  const bool corrupt = (b.flags & V4L2_BUF_FLAG_ERROR) != 0 || b.index >= buffers_.size() ||
                       b.bytesused < frame_min_bytes_;
  if (!corrupt) {
    const auto* src = static_cast<const std::uint8_t*>(buffers_[b.index].start);
    const std::ptrdiff_t ss = bytes_per_line_;
    const int w = config_.width, h = config_.height;
    if (fourcc_ == V4L2_PIX_FMT_GREY) {
      CopyGrey8(src, ss, w, h, slot.data, slot.stride);
    } else if (fourcc_ == V4L2_PIX_FMT_Y16) {
      if (config_.pixel_format == PixelFormat::kGrey16) {
        for (int y = 0; y < h; ++y)
          std::memcpy(slot.data + y * slot.stride, src + y * ss, static_cast<std::size_t>(w) * 2);
      } else {
        Grey16ToGrey8(src, ss, w, h, 16, slot.data, slot.stride);  // Y16 is MSB-aligned
      }
    } else {
      YuyvToGrey8(src, ss, w, h, slot.data, slot.stride);
    }
    slot.frame_id = b.sequence;
    slot.timestamp_ns = static_cast<std::int64_t>(b.timestamp.tv_sec) * 1000000000LL +
                        static_cast<std::int64_t>(b.timestamp.tv_usec) * 1000LL;
  }
  if (int rc = Xioctl(VIDIOC_QBUF, &b); rc != 0) return DeviceError("VIDIOC_QBUF", -rc);
  if (corrupt) {
    ++stats_.bad;  // returned as -EBADMSG: a frame-level error (SourceStats), not a silent drop
    return Fail(-EBADMSG, "%s: driver flagged frame %u as corrupt", device_.c_str(), b.sequence);
  }
  slot.sequence = sequence_++;
  ++stats_.delivered;
  return 0;
}

int V4l2Source::RestartStreaming() {
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (int rc = Xioctl(VIDIOC_STREAMOFF, &type); rc != 0)  // dequeues every buffer
    return DeviceError("VIDIOC_STREAMOFF", -rc);
  for (std::uint32_t i = 0; i < buffers_.size(); ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (int rc = Xioctl(VIDIOC_QBUF, &b); rc != 0) return DeviceError("VIDIOC_QBUF", -rc);
  }
  if (int rc = Xioctl(VIDIOC_STREAMON, &type); rc != 0) return DeviceError("VIDIOC_STREAMON", -rc);
  return 0;
}

int V4l2Source::stop() {
  if (streaming_ && fd_ >= 0) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    Xioctl(VIDIOC_STREAMOFF, &type);
  }
  streaming_ = false;
  ReleaseBuffers();
  if (state_ == SourceState::kRunning || state_ == SourceState::kEnded)
    state_ = SourceState::kConfigured;
  return 0;
}

void V4l2Source::close() {
  stop();
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  state_ = SourceState::kClosed;
}

}  // namespace tribors::camera
