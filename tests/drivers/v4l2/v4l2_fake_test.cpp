// V4l2Source against a fake capture device, for the paths vivid cannot show (and for machines
// without vivid, such as CI): frames flagged corrupt or one row short, a driver buffer smaller
// than a frame, EIO from VIDIOC_DQBUF (temporary: the stream is restarted), ENODEV (lost),
// row padding, and the Y16 / YUYV conversions. This binary defines open(), ioctl() and mmap():
// definitions in the executable take precedence over libc's (ELF symbol interposition). Calls on
// anything but the fake node go to libc's own (dlsym RTLD_NEXT). The fake's file descriptor is
// a real eventfd in semaphore mode, one count per finished buffer, so the driver's poll() works
// unchanged.
#include <dlfcn.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <sys/eventfd.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstdarg>
#include <cstdint>
#include <cstring>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include "drivers/camera/frame.hpp"
#include "drivers/camera/v4l2_source.hpp"

namespace {

constexpr const char* kNode = "/dev/tribors-fake-video";
constexpr std::uint32_t kOffsetStep = 1u << 24;  // mmap offset of buffer i: i * kOffsetStep

struct FakeBuffer {
  std::uint32_t length = 0;
  void* mapped = nullptr;
  std::uint32_t bytesused = 0;
  std::uint32_t flags = 0;
  std::uint32_t sequence = 0;
};

struct FakeDevice {
  // Set up by the test:
  std::vector<std::uint32_t> formats = {V4L2_PIX_FMT_GREY};
  std::uint32_t width = 64, height = 48;
  std::uint32_t padding = 0;       ///< bytes per line beyond the pixels
  std::uint32_t buffer_slack = 0;  ///< bytes missing from each buffer (a too-small driver buffer)
  // State:
  int fd = -1;
  std::uint32_t pixelformat = V4L2_PIX_FMT_GREY;
  std::vector<FakeBuffer> buffers;
  std::deque<std::uint32_t> queued, done;
  bool streaming = false;
  std::uint32_t next_sequence = 0;
  int dqbuf_errno = 0;             ///< the next DQBUF fails with this
  bool error_eats_buffer = false;  ///< ... having dequeued a buffer without saying which
  int streamoffs = 0;

  std::uint32_t Bpp() const { return pixelformat == V4L2_PIX_FMT_GREY ? 1 : 2; }
  std::uint32_t BytesPerLine() const { return width * Bpp() + padding; }
  std::uint32_t SizeImage() const { return BytesPerLine() * height; }
};

std::mutex g_mutex;
FakeDevice g_dev;

void DrainEventfd() {
  std::uint64_t v;
  while (read(g_dev.fd, &v, sizeof v) == static_cast<ssize_t>(sizeof v)) {
  }
}

void Signal() {
  const std::uint64_t one = 1;
  EXPECT_EQ(write(g_dev.fd, &one, sizeof one), static_cast<ssize_t>(sizeof one));
}

/// The device fills the oldest queued buffer: pixel (x, y) = value + x + y (mod 256; Y16 holds
/// it in the high byte, YUYV in the luma bytes); false when no buffer is queued.
bool Produce(std::uint8_t value, std::uint32_t flags = 0, std::int64_t short_by = 0) {
  std::lock_guard lock(g_mutex);
  FakeDevice& d = g_dev;
  if (!d.streaming || d.queued.empty()) return false;
  const std::uint32_t i = d.queued.front();
  d.queued.pop_front();
  FakeBuffer& b = d.buffers[i];
  auto* p = static_cast<std::uint8_t*>(b.mapped);
  if (p != nullptr) {
    for (std::uint32_t y = 0; y < d.height; ++y)
      for (std::uint32_t x = 0; x < d.width; ++x) {
        const auto v = static_cast<std::uint8_t>(value + x + y);
        std::uint8_t* row = p + static_cast<std::size_t>(y) * d.BytesPerLine();
        if (d.pixelformat == V4L2_PIX_FMT_GREY) {
          row[x] = v;
        } else if (d.pixelformat == V4L2_PIX_FMT_Y16) {
          row[2 * x] = 0x5A;  // low byte: dropped by the 8-bit conversion
          row[2 * x + 1] = v;
        } else {  // YUYV: Y0 U Y1 V
          row[2 * x] = v;
          row[2 * x + 1] = 0x80;
        }
      }
  }
  b.bytesused = static_cast<std::uint32_t>(static_cast<std::int64_t>(d.SizeImage()) - short_by);
  b.flags = flags;
  b.sequence = d.next_sequence++;
  d.done.push_back(i);
  Signal();
  return true;
}

void ResetFake() {
  std::lock_guard lock(g_mutex);
  const int fd = g_dev.fd;
  g_dev = FakeDevice{};
  g_dev.fd = fd;
  if (fd >= 0) DrainEventfd();
}

int FakeIoctl(unsigned long request, void* arg) {
  std::lock_guard lock(g_mutex);
  FakeDevice& d = g_dev;
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* c = static_cast<v4l2_capability*>(arg);
      *c = {};
      std::strcpy(reinterpret_cast<char*>(c->driver), "fake");
      std::strcpy(reinterpret_cast<char*>(c->card), "tribors fake camera");
      std::strcpy(reinterpret_cast<char*>(c->bus_info), "fake:0");
      c->capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* f = static_cast<v4l2_fmtdesc*>(arg);
      if (f->index >= d.formats.size()) return errno = EINVAL, -1;
      f->pixelformat = d.formats[f->index];
      return 0;
    }
    case VIDIOC_S_FMT:
    case VIDIOC_G_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (request == VIDIOC_S_FMT) {
        if (d.streaming || !d.buffers.empty()) return errno = EBUSY, -1;
        for (std::uint32_t k : d.formats)
          if (k == f->fmt.pix.pixelformat) d.pixelformat = k;
        d.width = f->fmt.pix.width;
        d.height = f->fmt.pix.height;
      }
      f->fmt.pix.width = d.width;
      f->fmt.pix.height = d.height;
      f->fmt.pix.pixelformat = d.pixelformat;
      f->fmt.pix.bytesperline = d.BytesPerLine();
      f->fmt.pix.sizeimage = d.SizeImage();
      return 0;
    }
    case VIDIOC_S_PARM:
    case VIDIOC_QUERYCTRL:
    case VIDIOC_S_CTRL:
      return errno = EINVAL, -1;  // no rate, exposure or gain control
    case VIDIOC_REQBUFS: {
      auto* r = static_cast<v4l2_requestbuffers*>(arg);
      if (d.streaming) return errno = EBUSY, -1;
      d.buffers.assign(r->count, FakeBuffer{});
      for (FakeBuffer& b : d.buffers)
        b.length = d.SizeImage() - d.buffer_slack;
      d.queued.clear();
      d.done.clear();
      return 0;
    }
    case VIDIOC_QUERYBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->index >= d.buffers.size()) return errno = EINVAL, -1;
      b->length = d.buffers[b->index].length;
      b->m.offset = b->index * kOffsetStep;
      return 0;
    }
    case VIDIOC_QBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->index >= d.buffers.size()) return errno = EINVAL, -1;
      for (std::uint32_t q : d.queued)
        if (q == b->index) return errno = EINVAL, -1;  // queued twice
      d.queued.push_back(b->index);
      return 0;
    }
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (d.dqbuf_errno != 0) {
        const int e = d.dqbuf_errno;
        if (d.error_eats_buffer && !d.done.empty()) {
          d.done.pop_front();  // gone: neither returned nor queued
          std::uint64_t v;
          EXPECT_EQ(read(d.fd, &v, sizeof v), static_cast<ssize_t>(sizeof v));
        }
        d.dqbuf_errno = 0;
        return errno = e, -1;
      }
      if (d.done.empty()) return errno = EAGAIN, -1;
      std::uint64_t v;
      EXPECT_EQ(read(d.fd, &v, sizeof v), static_cast<ssize_t>(sizeof v));
      const std::uint32_t i = d.done.front();
      d.done.pop_front();
      b->index = i;
      b->bytesused = d.buffers[i].bytesused;
      b->flags = d.buffers[i].flags;
      b->sequence = d.buffers[i].sequence;
      b->timestamp = {1, static_cast<long>(b->sequence)};
      return 0;
    }
    case VIDIOC_STREAMON:
      d.streaming = true;
      return 0;
    case VIDIOC_STREAMOFF:  // every buffer back to the application
      d.streaming = false;
      d.queued.clear();
      d.done.clear();
      DrainEventfd();
      ++d.streamoffs;
      return 0;
    default:
      return errno = ENOTTY, -1;
  }
}

}  // namespace

extern "C" {

int open(const char* path, int flags, ...) {
  mode_t mode = 0;
  if (flags & (O_CREAT | O_TMPFILE)) {
    va_list ap;
    va_start(ap, flags);
    mode = static_cast<mode_t>(va_arg(ap, int));
    va_end(ap);
  }
  if (std::strcmp(path, kNode) == 0) {
    std::lock_guard lock(g_mutex);
    g_dev.fd = eventfd(0, EFD_SEMAPHORE | EFD_NONBLOCK | EFD_CLOEXEC);
    return g_dev.fd;
  }
  using OpenFn = int (*)(const char*, int, ...);
  static const auto real = reinterpret_cast<OpenFn>(dlsym(RTLD_NEXT, "open"));
  return real(path, flags, mode);
}

int ioctl(int fd, unsigned long request, ...) {
  va_list ap;
  va_start(ap, request);
  void* arg = va_arg(ap, void*);
  va_end(ap);
  int fake_fd;
  {
    std::lock_guard lock(g_mutex);
    fake_fd = g_dev.fd;
  }
  if (fd >= 0 && fd == fake_fd) return FakeIoctl(request, arg);
  using IoctlFn = int (*)(int, unsigned long, ...);
  static const auto real = reinterpret_cast<IoctlFn>(dlsym(RTLD_NEXT, "ioctl"));
  return real(fd, request, arg);
}

void* mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset) {
  using MmapFn = void* (*)(void*, size_t, int, int, int, off_t);
  static const auto real = reinterpret_cast<MmapFn>(dlsym(RTLD_NEXT, "mmap"));
  std::lock_guard lock(g_mutex);
  if (fd < 0 || fd != g_dev.fd) return real(addr, length, prot, flags, fd, offset);
  // A buffer of the fake: anonymous memory standing in for the driver's.
  const std::size_t i = static_cast<std::size_t>(offset) / kOffsetStep;
  if (offset % kOffsetStep != 0 || i >= g_dev.buffers.size() || length != g_dev.buffers[i].length)
    return errno = EINVAL, MAP_FAILED;
  void* p = real(addr, length, prot, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p != MAP_FAILED) g_dev.buffers[i].mapped = p;
  return p;
}

int close(int fd) {
  {
    std::lock_guard lock(g_mutex);
    if (fd >= 0 && fd == g_dev.fd) g_dev.fd = -1;  // the number may be reused by another file
  }
  using CloseFn = int (*)(int);
  static const auto real = reinterpret_cast<CloseFn>(dlsym(RTLD_NEXT, "close"));
  return real(fd);
}

}  // extern "C"

namespace tribors::camera {
namespace {

class FakeV4l2 : public ::testing::Test {
 protected:
  void SetUp() override { ResetFake(); }
  void TearDown() override { ResetFake(); }

  /// A source configured for the fake's 64 x 48 and started with 4 buffers.
  static void Start(V4l2Source& source, std::vector<std::string>* adjustments = nullptr) {
    ASSERT_EQ(source.open(), 0) << source.reason();
    StreamConfig config;
    config.width = 64;
    config.height = 48;
    config.buffer_count = 4;
    ASSERT_EQ(source.configure(config, adjustments), 0) << source.reason();
    ASSERT_EQ(source.start(), 0) << source.reason();
  }
  /// Pixel (x, y) of the frame in `slot` against Produce(value)'s pattern.
  static int Mismatches(const FrameSlot& slot, std::uint8_t value) {
    int bad = 0;
    for (int y = 0; y < slot.height; ++y)
      for (int x = 0; x < slot.width; ++x)
        bad += slot.data[y * slot.stride + x] != static_cast<std::uint8_t>(value + x + y);
    return bad;
  }
};

TEST_F(FakeV4l2, GreyFramesWithRowPaddingArriveWholeAndInOrder) {
  g_dev.padding = 16;
  V4l2Source source(kNode, {});
  std::vector<std::string> adjustments;
  Start(source, &adjustments);
  EXPECT_EQ(source.fourcc(), V4L2_PIX_FMT_GREY);
  OwnedFrame frame(source.frame_bytes());
  EXPECT_EQ(source.grab(frame.slot(), 0), -ETIMEDOUT);
  for (int k = 0; k < 10; ++k) {  // more frames than buffers: each one is queued again
    ASSERT_TRUE(Produce(static_cast<std::uint8_t>(10 * k)));
    ASSERT_EQ(source.grab(frame.slot(), 100), 0) << source.reason();
    EXPECT_EQ(frame.slot().width, 64);
    EXPECT_EQ(frame.slot().height, 48);
    EXPECT_EQ(frame.slot().frame_id, static_cast<std::uint64_t>(k));
    EXPECT_EQ(Mismatches(frame.slot(), static_cast<std::uint8_t>(10 * k)), 0) << "frame " << k;
  }
  EXPECT_EQ(source.stats().delivered, 10u);
  EXPECT_EQ(source.stats().timeouts, 1u);
  source.close();
}

TEST_F(FakeV4l2, Y16AndYuyvConvertToGrey8) {
  for (const std::uint32_t fourcc : {V4L2_PIX_FMT_Y16, V4L2_PIX_FMT_YUYV}) {
    SCOPED_TRACE(fourcc == V4L2_PIX_FMT_Y16 ? "Y16" : "YUYV");
    ResetFake();
    g_dev.formats = {fourcc};
    V4l2Source source(kNode, {});
    Start(source);
    EXPECT_EQ(source.fourcc(), fourcc);
    OwnedFrame frame(source.frame_bytes());
    ASSERT_TRUE(Produce(200));  // pixels 200..310: wrap at 256 in the pattern
    ASSERT_EQ(source.grab(frame.slot(), 100), 0) << source.reason();
    EXPECT_EQ(frame.slot().format, PixelFormat::kGrey8);
    EXPECT_EQ(Mismatches(frame.slot(), 200), 0);
    source.close();
  }
}

TEST_F(FakeV4l2, CorruptAndShortFramesAreBadAndTheStreamGoesOn) {
  V4l2Source source(kNode, {});
  Start(source);
  OwnedFrame frame(source.frame_bytes());
  ASSERT_TRUE(Produce(1, V4L2_BUF_FLAG_ERROR));
  EXPECT_EQ(source.grab(frame.slot(), 100), -EBADMSG);
  EXPECT_NE(std::string(source.reason()).find("corrupt"), std::string::npos) << source.reason();
  ASSERT_TRUE(Produce(2, 0, 1));  // one byte short of the last row
  EXPECT_EQ(source.grab(frame.slot(), 100), -EBADMSG);
  ASSERT_TRUE(Produce(3));
  ASSERT_EQ(source.grab(frame.slot(), 100), 0) << source.reason();
  EXPECT_EQ(Mismatches(frame.slot(), 3), 0);
  EXPECT_EQ(source.stats().bad, 2u);
  EXPECT_EQ(source.stats().delivered, 1u);
  // Every buffer went back to the driver: four more frames fit.
  for (int k = 0; k < 4; ++k)
    EXPECT_TRUE(Produce(4));
}

TEST_F(FakeV4l2, ADriverBufferSmallerThanAFrameIsRefusedAtStart) {
  g_dev.buffer_slack = 1;
  V4l2Source source(kNode, {});
  ASSERT_EQ(source.open(), 0) << source.reason();
  StreamConfig config;
  config.width = 64;
  config.height = 48;
  ASSERT_EQ(source.configure(config, nullptr), 0) << source.reason();
  EXPECT_EQ(source.start(), -EINVAL);
  EXPECT_NE(std::string(source.reason()).find("a frame needs 3072"), std::string::npos)
      << source.reason();
}

// EIO from DQBUF can be temporary (signal loss), and the driver may have kept the buffer: the
// source restarts the stream (every buffer queued again) and reports a bad frame; it reported a
// lost device at once before. Four in a row are a lost device.
TEST_F(FakeV4l2, EioFromDqbufRestartsTheStreamAndOnlyRepeatedEioIsALostDevice) {
  V4l2Source source(kNode, {});
  Start(source);
  OwnedFrame frame(source.frame_bytes());
  for (int round = 0; round < 3; ++round) {
    SCOPED_TRACE("round " + std::to_string(round));
    ASSERT_TRUE(Produce(5));
    {
      std::lock_guard lock(g_mutex);
      g_dev.dqbuf_errno = EIO;
      g_dev.error_eats_buffer = true;
    }
    EXPECT_EQ(source.grab(frame.slot(), 100), -EBADMSG) << source.reason();
    EXPECT_NE(std::string(source.reason()).find("stream restarted"), std::string::npos)
        << source.reason();
    ASSERT_EQ(source.state(), SourceState::kRunning);
  }
  EXPECT_EQ(g_dev.streamoffs, 3);
  {
    std::lock_guard lock(g_mutex);
    EXPECT_EQ(g_dev.queued.size(), 4u) << "a buffer the driver kept was not queued again";
  }
  ASSERT_TRUE(Produce(6));
  ASSERT_EQ(source.grab(frame.slot(), 100), 0) << source.reason();  // a frame resets the count
  EXPECT_EQ(Mismatches(frame.slot(), 6), 0);
  EXPECT_EQ(source.stats().bad, 3u);

  for (int k = 0; k < 4; ++k) {
    ASSERT_TRUE(Produce(7));
    {
      std::lock_guard lock(g_mutex);
      g_dev.dqbuf_errno = EIO;
    }
    const int rc = source.grab(frame.slot(), 100);
    if (k < 3) {
      EXPECT_EQ(rc, -EBADMSG) << source.reason();
    } else {
      EXPECT_EQ(rc, -ENODEV) << source.reason();
      EXPECT_NE(std::string(source.reason()).find("device lost"), std::string::npos)
          << source.reason();
      EXPECT_EQ(source.state(), SourceState::kError);
    }
  }
}

TEST_F(FakeV4l2, EnodevFromDqbufIsALostDeviceAndReopenRecovers) {
  V4l2Source source(kNode, {});
  Start(source);
  OwnedFrame frame(source.frame_bytes());
  ASSERT_TRUE(Produce(8));
  {
    std::lock_guard lock(g_mutex);
    g_dev.dqbuf_errno = ENODEV;
  }
  EXPECT_EQ(source.grab(frame.slot(), 100), -ENODEV);
  EXPECT_EQ(source.state(), SourceState::kError);
  EXPECT_EQ(source.grab(frame.slot(), 100), -ENODEV);  // stays lost until reopened
  source.close();
  ResetFake();
  Start(source);
  ASSERT_TRUE(Produce(9));
  ASSERT_EQ(source.grab(frame.slot(), 100), 0) << source.reason();
  EXPECT_EQ(Mismatches(frame.slot(), 9), 0);
}

}  // namespace
}  // namespace tribors::camera
