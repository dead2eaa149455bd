#pragma once
/// The .trrec recording format (version 1) and its writer and mmap reader. No OpenCV.
///
/// Layout (all integers little-endian; the file is written and read on little-endian hosts):
///
///     RecordingHeader                    256 bytes at offset 0
///     frame record 0                     at header_size
///     frame record 1                     at header_size + record_bytes
///     ...
///     frame record i = RecordFrameHeader (32 bytes) + payload (frame_bytes) + zero padding
///                      to a multiple of 8 (record_bytes = 32 + round_up(frame_bytes, 8))
///
/// Every record has the same size, so frame i is found without an index and a reader can resync
/// after a damaged record. The header carries a CRC of its fixed part; each frame header a CRC of
/// itself and of the payload.
///
/// Crash safety: the writer appends a complete record with one write, then rewrites the 8-byte
/// `frame_count` at the end of the header. A process killed between the two leaves a count that
/// is one short; a process killed inside the record write leaves a partial last record. The
/// reader therefore scans the records the file size allows (not the count): every complete
/// record with valid CRCs is playable, a partial tail is reported as one truncated frame, and a
/// count larger than what the file holds reports the missing frames as truncated, at most
/// kMaxMissingFrames of them (the count is not covered by a CRC: a damaged one must not make a
/// reader walk 2^64 frames).

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <type_traits>

#include "drivers/camera/frame.hpp"

namespace tribors::camera {

inline constexpr char kRecordingMagic[8] = {'T', 'R', 'R', 'E', 'C', '\r', '\n', '\x1a'};
inline constexpr std::uint32_t kRecordingVersion = 1;
inline constexpr std::uint32_t kFrameMagic = 0x52465254u;  // "TRFR" in file order
/// [frames] a header count beyond the records in the file adds at most this many truncated ones.
inline constexpr std::uint64_t kMaxMissingFrames = 4096;

/// Camera metadata stored with a recording (informational; strings are NUL-terminated).
struct RecordingMetadata {
  char source_uri[96] = {};    ///< where the frames came from
  char camera_model[40] = {};  ///< vendor/model, if known
  char camera_serial[32] = {};
  double exposure_us = -1.0;         ///< [us] < 0: unknown
  double gain_db = -1.0;             ///< [dB] < 0: unknown
  double frame_rate_hz = 0.0;        ///< [Hz] nominal, 0: unknown
  std::int64_t created_unix_ns = 0;  ///< [ns] since 1970 (wall clock, when the file was created)
};

/// On-disk header (ABI).
struct RecordingHeader {
  char magic[8];
  std::uint32_t version;
  std::uint32_t header_size;   ///< [bytes] offset of record 0 (256)
  std::uint32_t width;         ///< [px]
  std::uint32_t height;        ///< [px]
  std::uint32_t pixel_format;  ///< PixelFormat
  std::uint32_t frame_bytes;   ///< [bytes] payload per frame = width * height * bytes per pixel
  std::uint32_t record_bytes;  ///< [bytes] per frame record
  std::uint32_t reserved0;
  double exposure_us;
  double gain_db;
  double frame_rate_hz;
  std::int64_t created_unix_ns;
  char source_uri[96];
  char camera_model[40];
  char camera_serial[32];
  std::uint8_t reserved1[4];
  std::uint32_t header_crc;   ///< CRC-32 of bytes [0, offsetof(header_crc))
  std::uint64_t frame_count;  ///< frames written (updated after each frame; may be stale)
};
static_assert(sizeof(RecordingHeader) == 256, "trrec header ABI");
static_assert(std::is_trivially_copyable_v<RecordingHeader>);

/// On-disk frame header (ABI).
struct RecordFrameHeader {
  std::uint32_t magic;          ///< kFrameMagic
  std::uint32_t payload_bytes;  ///< == RecordingHeader::frame_bytes
  std::uint64_t frame_id;       ///< the source's frame id
  std::int64_t timestamp_ns;    ///< [ns] capture time on the source's clock
  std::uint32_t payload_crc;    ///< CRC-32 of the payload
  std::uint32_t header_crc;     ///< CRC-32 of the 28 bytes before it
};
static_assert(sizeof(RecordFrameHeader) == 32, "trrec frame header ABI");

constexpr std::uint64_t RecordBytes(std::uint32_t frame_bytes) {
  return sizeof(RecordFrameHeader) + ((static_cast<std::uint64_t>(frame_bytes) + 7u) & ~7ull);
}

/// Appends frames to a new recording. Not copyable; close() (or the destructor) finishes it.
class RecordingWriter {
 public:
  RecordingWriter() = default;
  ~RecordingWriter();
  RecordingWriter(const RecordingWriter&) = delete;
  RecordingWriter& operator=(const RecordingWriter&) = delete;

  /// Creates (truncates) `path` and writes the header. 0 or -errno / -EINVAL (reason()).
  int open(const std::string& path, int width, int height, PixelFormat format,
           const RecordingMetadata& metadata);
  /// Appends one frame of width x height pixels; `stride` in bytes (>= width * bpp). Writes the
  /// record then updates the header's count. Does not allocate.
  int write(const std::uint8_t* pixels, std::ptrdiff_t stride, std::uint64_t frame_id,
            std::int64_t timestamp_ns);
  /// A FrameSlot of the recording's geometry and format.
  int write(const FrameSlot& slot);
  /// fdatasync(): makes written frames survive a power loss (a killed process loses nothing).
  int flush();
  int close();

  [[nodiscard]] std::uint64_t frame_count() const { return count_; }
  [[nodiscard]] const char* reason() const { return reason_.c_str(); }

 private:
  int Fail(int code, const std::string& message);
  int fd_ = -1;
  std::string path_;
  RecordingHeader header_{};
  std::uint64_t count_ = 0;
  std::unique_ptr<std::uint8_t[]> record_;  // one record, allocated in open()
  std::string reason_;
};

enum class FrameStatus {
  kOk,
  kTruncated,   ///< the record is cut off by the end of the file (or missing entirely)
  kBadHeader,   ///< wrong magic, size or header CRC
  kBadPayload,  ///< payload CRC mismatch
};
const char* FrameStatusName(FrameStatus status);

/// One frame of a recording, as read from the mapping (pointers valid while the reader lives).
struct RecordedFrame {
  FrameStatus status = FrameStatus::kTruncated;
  std::uint64_t frame_id = 0;
  std::int64_t timestamp_ns = 0;
  const std::uint8_t* pixels = nullptr;  ///< width * height * bpp bytes, rows packed (kOk only)
};

/// Reads a recording with pread() (no mapping: a file that shrinks under the reader gives a
/// truncated frame, not SIGBUS). Validates the header at open() and allocates one record's buffer
/// there; frames are checked (both CRCs) when read.
class RecordingReader {
 public:
  RecordingReader() = default;
  ~RecordingReader();
  RecordingReader(const RecordingReader&) = delete;
  RecordingReader& operator=(const RecordingReader&) = delete;

  /// 0, or -errno (file), -EINVAL (not a recording / bad header) / -ENOTSUP (version) with a
  /// reason naming the file.
  int open(const std::string& path);
  void close();

  [[nodiscard]] const RecordingHeader& header() const { return header_; }
  [[nodiscard]] int width() const { return static_cast<int>(header_.width); }
  [[nodiscard]] int height() const { return static_cast<int>(header_.height); }
  [[nodiscard]] PixelFormat format() const {
    return static_cast<PixelFormat>(header_.pixel_format);
  }
  [[nodiscard]] std::size_t frame_bytes() const { return header_.frame_bytes; }
  /// Frames to play: the records the file size holds incl. a partial tail, or the header's count
  /// when larger, but no more than kMaxMissingFrames beyond them.
  [[nodiscard]] std::uint64_t frame_count() const { return frames_; }
  /// Complete records present in the file.
  [[nodiscard]] std::uint64_t complete_records() const { return complete_; }
  /// True when the header's count differs from the complete records found (crash mid-write).
  [[nodiscard]] bool count_stale() const { return header_.frame_count != complete_; }
  /// Frame i < frame_count(). Checks CRCs; no allocation. Its pixels lie in the reader's record
  /// buffer: valid until the next frame() or close(). A record that can no longer be read whole
  /// (the file shrank) is kTruncated.
  [[nodiscard]] RecordedFrame frame(std::uint64_t index) const;
  [[nodiscard]] const char* reason() const { return reason_.c_str(); }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  int Fail(int code, const std::string& message);
  std::string path_;
  int fd_ = -1;
  std::unique_ptr<std::uint8_t[]> record_;  ///< one record (frame() reads into it)
  RecordingHeader header_{};
  std::uint64_t frames_ = 0;
  std::uint64_t complete_ = 0;
  std::string reason_;
};

}  // namespace tribors::camera
