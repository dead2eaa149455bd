#include "drivers/camera/recording.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <new>

#include "core/util/crc32.hpp"

namespace tribors::camera {
namespace {

std::string Errno(int e) {
  return std::strerror(e);
}

int WriteAll(int fd, const void* data, std::size_t size, off_t offset) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  while (size > 0) {
    const ssize_t n = ::pwrite(fd, p, size, offset);
    if (n < 0) {
      if (errno == EINTR) continue;
      return -errno;
    }
    p += n;
    size -= static_cast<std::size_t>(n);
    offset += n;
  }
  return 0;
}

void CopyString(char* dst, std::size_t size, const char* src) {
  std::size_t n = ::strnlen(src, size - 1);
  std::memcpy(dst, src, n);
  dst[n] = '\0';
}

}  // namespace

const char* FrameStatusName(FrameStatus status) {
  switch (status) {
    case FrameStatus::kOk:
      return "ok";
    case FrameStatus::kTruncated:
      return "truncated";
    case FrameStatus::kBadHeader:
      return "bad frame header";
    case FrameStatus::kBadPayload:
      return "payload CRC mismatch";
  }
  return "unknown";
}

// ---------------------------------------------------------------------------------------------
// Writer

RecordingWriter::~RecordingWriter() {
  close();
}

int RecordingWriter::Fail(int code, const std::string& message) {
  reason_ = path_ + ": " + message;
  return code;
}

int RecordingWriter::open(const std::string& path, int width, int height, PixelFormat format,
                          const RecordingMetadata& metadata) {
  close();
  path_ = path;
  reason_.clear();
  const int bpp = BytesPerPixel(format);
  if (bpp == 0) return Fail(-EINVAL, "unknown pixel format");
  if (width <= 0 || height <= 0 || width > 65535 || height > 65535)
    return Fail(-EINVAL, "image size " + std::to_string(width) + "x" + std::to_string(height) +
                             " out of range 1..65535");
  const std::uint64_t frame_bytes = static_cast<std::uint64_t>(width) * height * bpp;
  if (frame_bytes > 0xFFFFFFF0ull) return Fail(-EINVAL, "frame too large");

  std::memset(&header_, 0, sizeof(header_));
  std::memcpy(header_.magic, kRecordingMagic, sizeof(kRecordingMagic));
  header_.version = kRecordingVersion;
  header_.header_size = sizeof(RecordingHeader);
  header_.width = static_cast<std::uint32_t>(width);
  header_.height = static_cast<std::uint32_t>(height);
  header_.pixel_format = static_cast<std::uint32_t>(format);
  header_.frame_bytes = static_cast<std::uint32_t>(frame_bytes);
  header_.record_bytes = static_cast<std::uint32_t>(RecordBytes(header_.frame_bytes));
  header_.exposure_us = metadata.exposure_us;
  header_.gain_db = metadata.gain_db;
  header_.frame_rate_hz = metadata.frame_rate_hz;
  header_.created_unix_ns = metadata.created_unix_ns;
  CopyString(header_.source_uri, sizeof(header_.source_uri), metadata.source_uri);
  CopyString(header_.camera_model, sizeof(header_.camera_model), metadata.camera_model);
  CopyString(header_.camera_serial, sizeof(header_.camera_serial), metadata.camera_serial);
  header_.header_crc = Crc32(&header_, offsetof(RecordingHeader, header_crc));
  header_.frame_count = 0;

  record_.reset(new std::uint8_t[header_.record_bytes]);
  std::memset(record_.get(), 0, header_.record_bytes);

  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    const int e = errno;
    return Fail(-e, "cannot create: " + Errno(e));
  }
  if (int rc = WriteAll(fd_, &header_, sizeof(header_), 0); rc < 0) {
    ::close(fd_);
    fd_ = -1;
    return Fail(rc, "cannot write header: " + Errno(-rc));
  }
  count_ = 0;
  return 0;
}

int RecordingWriter::write(const std::uint8_t* pixels, std::ptrdiff_t stride,
                           std::uint64_t frame_id, std::int64_t timestamp_ns) {
  if (fd_ < 0) return Fail(-EBADF, "not open");
  const std::size_t row_bytes = static_cast<std::size_t>(header_.width) *
                                BytesPerPixel(static_cast<PixelFormat>(header_.pixel_format));
  if (pixels == nullptr || stride < static_cast<std::ptrdiff_t>(row_bytes))
    return Fail(-EINVAL, "frame stride smaller than a row");
  std::uint8_t* payload = record_.get() + sizeof(RecordFrameHeader);
  for (std::uint32_t y = 0; y < header_.height; ++y)
    std::memcpy(payload + y * row_bytes, pixels + y * stride, row_bytes);

  RecordFrameHeader fh{};
  fh.magic = kFrameMagic;
  fh.payload_bytes = header_.frame_bytes;
  fh.frame_id = frame_id;
  fh.timestamp_ns = timestamp_ns;
  fh.payload_crc = Crc32(payload, header_.frame_bytes);
  fh.header_crc = Crc32(&fh, offsetof(RecordFrameHeader, header_crc));
  std::memcpy(record_.get(), &fh, sizeof(fh));

  const off_t offset = static_cast<off_t>(header_.header_size + count_ * header_.record_bytes);
  if (int rc = WriteAll(fd_, record_.get(), header_.record_bytes, offset); rc < 0)
    return Fail(rc, "cannot write frame " + std::to_string(count_) + ": " + Errno(-rc));
  // The record is complete on disk (page cache) before the count says so.
  const std::uint64_t count = count_ + 1;
  if (int rc = WriteAll(fd_, &count, sizeof(count), offsetof(RecordingHeader, frame_count)); rc < 0)
    return Fail(rc, "cannot update frame count: " + Errno(-rc));
  count_ = count;
  header_.frame_count = count;
  return 0;
}

int RecordingWriter::write(const FrameSlot& slot) {
  if (fd_ < 0) return Fail(-EBADF, "not open");
  if (slot.width != static_cast<int>(header_.width) ||
      slot.height != static_cast<int>(header_.height) ||
      static_cast<std::uint32_t>(slot.format) != header_.pixel_format)
    return Fail(-EINVAL, "frame " + std::to_string(slot.width) + "x" + std::to_string(slot.height) +
                             " " + PixelFormatName(slot.format) + " does not match the recording");
  return write(slot.data, slot.stride, slot.frame_id, slot.timestamp_ns);
}

int RecordingWriter::flush() {
  if (fd_ < 0) return 0;
  if (::fdatasync(fd_) != 0) {
    const int e = errno;
    return Fail(-e, "fdatasync: " + Errno(e));
  }
  return 0;
}

int RecordingWriter::close() {
  if (fd_ < 0) return 0;
  int rc = 0;
  if (::close(fd_) != 0) {
    const int e = errno;
    rc = Fail(-e, "close: " + Errno(e));
  }
  fd_ = -1;
  record_.reset();
  return rc;
}

// ---------------------------------------------------------------------------------------------
// Reader

RecordingReader::~RecordingReader() {
  close();
}

void RecordingReader::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  frames_ = complete_ = 0;
  record_ = {};  // the record buffer goes with the file
}

int RecordingReader::Fail(int code, const std::string& message) {
  reason_ = path_ + ": " + message;
  close();
  return code;
}

namespace {

/// Reads exactly `size` bytes at `offset`; false on an error or a short read (end of file).
bool ReadAll(int fd, void* data, std::size_t size, off_t offset) {
  auto* p = static_cast<std::uint8_t*>(data);
  while (size > 0) {
    const ssize_t n = ::pread(fd, p, size, offset);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    p += n;
    size -= static_cast<std::size_t>(n);
    offset += n;
  }
  return true;
}

/// The header's text fields, which readers print: NUL-terminated within their field.
const char* UnterminatedText(const RecordingHeader& h) {
  if (strnlen(h.source_uri, sizeof h.source_uri) == sizeof h.source_uri) return "source_uri";
  if (strnlen(h.camera_model, sizeof h.camera_model) == sizeof h.camera_model)
    return "camera_model";
  if (strnlen(h.camera_serial, sizeof h.camera_serial) == sizeof h.camera_serial)
    return "camera_serial";
  return nullptr;
}

}  // namespace

int RecordingReader::open(const std::string& path) {
  close();
  path_ = path;
  reason_.clear();
  // O_NONBLOCK: a FIFO's open() would wait for a writer; the S_ISREG test below refuses it.
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd_ < 0) {
    const int e = errno;
    return Fail(-e, "cannot open: " + Errno(e));
  }
  struct stat st {};
  if (::fstat(fd_, &st) != 0) {
    const int e = errno;
    return Fail(-e, "cannot stat: " + Errno(e));
  }
  if (!S_ISREG(st.st_mode))
    return Fail(-EINVAL, S_ISFIFO(st.st_mode)  ? "is a FIFO (named pipe), expected a regular file"
                         : S_ISDIR(st.st_mode) ? "is a directory, expected a file"
                                               : "is a device, expected a regular file");
  const auto size = static_cast<std::uint64_t>(st.st_size);
  if (size < sizeof(RecordingHeader))
    return Fail(-EINVAL, "not a tribors recording (" + std::to_string(size) +
                             " bytes, shorter than the 256-byte header)");
  if (!ReadAll(fd_, &header_, sizeof(header_), 0))
    return Fail(-EIO, "cannot read the header: " + Errno(errno ? errno : EIO));

  if (std::memcmp(header_.magic, kRecordingMagic, sizeof(kRecordingMagic)) != 0)
    return Fail(-EINVAL, "not a tribors recording (bad magic)");
  if (header_.version != kRecordingVersion)
    return Fail(-ENOTSUP, "recording version " + std::to_string(header_.version) +
                              " not supported (expected " + std::to_string(kRecordingVersion) +
                              ")");
  if (Crc32(&header_, offsetof(RecordingHeader, header_crc)) != header_.header_crc)
    return Fail(-EINVAL, "header CRC mismatch (corrupted header)");
  const int bpp = BytesPerPixel(static_cast<PixelFormat>(header_.pixel_format));
  if (bpp == 0)
    return Fail(-EINVAL, "unknown pixel format " + std::to_string(header_.pixel_format));
  // The writer's limits: 1..65535 px a side.
  if (header_.width > 65535 || header_.height > 65535)
    return Fail(-EINVAL, "image size " + std::to_string(header_.width) + "x" +
                             std::to_string(header_.height) + " out of range 1..65535");
  if (header_.header_size < sizeof(RecordingHeader) || header_.width == 0 || header_.height == 0 ||
      static_cast<std::uint64_t>(header_.width) * header_.height * bpp != header_.frame_bytes ||
      header_.record_bytes != RecordBytes(header_.frame_bytes))
    return Fail(-EINVAL, "inconsistent header (size/format/record length)");
  if (const char* field = UnterminatedText(header_))
    return Fail(-EINVAL, std::string("header field ") + field + " is not NUL-terminated");
  // The settings are informational, but they are copied and printed: finite, and a rate of at
  // most 1 MHz (0 = unknown).
  if (!std::isfinite(header_.exposure_us) || !std::isfinite(header_.gain_db) ||
      !(header_.frame_rate_hz >= 0 && header_.frame_rate_hz <= 1e6))
    return Fail(-EINVAL, "header settings out of range (exposure " +
                             std::to_string(header_.exposure_us) + " us, gain " +
                             std::to_string(header_.gain_db) + " dB, rate " +
                             std::to_string(header_.frame_rate_hz) + " Hz)");

  const std::uint64_t body = size - std::min<std::uint64_t>(size, header_.header_size);
  complete_ = body / header_.record_bytes;
  const std::uint64_t with_tail = complete_ + ((body % header_.record_bytes) != 0 ? 1 : 0);
  frames_ = std::max<std::uint64_t>(
      with_tail, std::min<std::uint64_t>(header_.frame_count, with_tail + kMaxMissingFrames));
  // One record's buffer, only for a file that holds one (a header that announces a huge frame
  // without the bytes allocates nothing).
  if (complete_ > 0) {
    record_.reset(new (std::nothrow) std::uint8_t[header_.record_bytes]);
    if (!record_)
      return Fail(-ENOMEM,
                  "no memory for a " + std::to_string(header_.record_bytes) + "-byte frame record");
  }
  return 0;
}

RecordedFrame RecordingReader::frame(std::uint64_t index) const {
  RecordedFrame out;
  if (fd_ < 0 || index >= frames_) return out;  // kTruncated
  if (index >= complete_) return out;           // cut off or missing
  // Read, not mapped: a file that shrinks under the reader (truncated, or rewritten by another
  // process) gives a short read here, where a mapping ended the process with SIGBUS.
  const auto offset =
      static_cast<off_t>(header_.header_size + index * std::uint64_t{header_.record_bytes});
  std::uint8_t* record = record_.get();
  if (!ReadAll(fd_, record, header_.record_bytes, offset)) return out;  // kTruncated: shrank
  RecordFrameHeader fh;
  std::memcpy(&fh, record, sizeof(fh));
  if (fh.magic != kFrameMagic || fh.payload_bytes != header_.frame_bytes ||
      Crc32(&fh, offsetof(RecordFrameHeader, header_crc)) != fh.header_crc) {
    out.status = FrameStatus::kBadHeader;
    return out;
  }
  out.frame_id = fh.frame_id;
  out.timestamp_ns = fh.timestamp_ns;
  const std::uint8_t* payload = record + sizeof(RecordFrameHeader);
  if (Crc32(payload, header_.frame_bytes) != fh.payload_crc) {
    out.status = FrameStatus::kBadPayload;
    return out;
  }
  out.status = FrameStatus::kOk;
  out.pixels = payload;
  return out;
}

}  // namespace tribors::camera
