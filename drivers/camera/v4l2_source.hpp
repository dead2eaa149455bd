#pragma once
/// V4L2Source: a V4L2 capture device (`v4l2:/dev/videoN`) through the FrameSource interface.
///
/// open(): VIDIOC_QUERYCAP (video capture + streaming required). configure(): picks the pixel
/// format (GREY, then Y16, then YUYV when `auto`; MJPEG is not supported), VIDIOC_S_FMT for the
/// asked size (the driver's answer is reported as an adjustment), VIDIOC_S_PARM for the frame
/// rate, and the exposure (V4L2_CID_EXPOSURE_ABSOLUTE, in 100 us units, with auto exposure off)
/// and gain (V4L2_CID_GAIN, in the driver's raw units: gain_db is passed as is) controls when
/// the device has them. start(): VIDIOC_REQBUFS (MMAP, buffer_count), QUERYBUF + mmap, QBUF all,
/// STREAMON. grab(): poll() with the timeout, DQBUF, convert into the slot, QBUF.
/// A DQBUF that fails with EIO (temporary, e.g. signal loss) restarts the stream and is a bad
/// frame (-EBADMSG); the 4th in a row, like ENODEV, is a device loss.
/// Device loss (ENODEV, or POLLERR after unplug) enters the Error state with -ENODEV; close()
/// and open() again recover once the node is back. Timestamps are the driver's buffer
/// timestamps (CLOCK_MONOTONIC on current kernels); frame_id is the buffer sequence number.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "drivers/camera/frame_source.hpp"

namespace tribors::camera {

enum class V4l2Format { kAuto, kGrey, kY16, kYuyv };

struct V4l2Options {
  V4l2Format format = V4l2Format::kAuto;
};

class V4l2Source final : public FrameSource {
 public:
  V4l2Source(std::string device, V4l2Options options, std::string uri = {});
  ~V4l2Source() override;

  int open() override;
  int configure(StreamConfig& config, std::vector<std::string>* adjustments) override;
  int start() override;
  int grab(FrameSlot& slot, int timeout_ms) override;
  int stop() override;
  void close() override;

  /// The negotiated V4L2 fourcc (after configure()).
  [[nodiscard]] std::uint32_t fourcc() const { return fourcc_; }
  /// True when `device` is a node of the vivid virtual driver (for tests).
  static bool IsVivid(const std::string& device);

 private:
  int Xioctl(unsigned long request, void* arg);
  int DeviceError(const char* what, int e);
  void ReleaseBuffers();
  /// STREAMOFF, QBUF of every buffer, STREAMON (after an EIO that may have lost a buffer).
  int RestartStreaming();

  /// DQBUF failing with EIO this many times in a row is a lost device (fewer: bad frames).
  static constexpr int kMaxIoErrorsInARow = 3;

  struct Buffer {
    void* start = nullptr;
    std::size_t length = 0;
  };
  std::string device_;
  V4l2Options options_;
  int fd_ = -1;
  std::uint32_t fourcc_ = 0;
  std::uint32_t bytes_per_line_ = 0;
  std::uint64_t frame_min_bytes_ = 0;  ///< ImageBytes() of the configured format
  std::uint32_t image_bytes_ = 0;
  std::vector<Buffer> buffers_;
  bool streaming_ = false;
  std::uint64_t sequence_ = 0;
  int io_errors_in_a_row_ = 0;
};

}  // namespace tribors::camera
