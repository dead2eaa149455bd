#pragma once
/// A small strict reader/writer of binary PGM (P5) files, 8 or 16 bits (maxval <= 65535,
/// 16-bit samples big-endian per Netpbm). No OpenCV, no allocation: callers give the buffers.
/// Strict: magic "P5", whitespace and '#' comments between fields, width/height 1..65535,
/// maxval 1..65535, exactly one whitespace byte after maxval, and exactly width*height samples
/// (trailing bytes are an error).

#include <cstddef>
#include <cstdint>

namespace tribors::camera {

struct PgmInfo {
  int width = 0;                ///< [px]
  int height = 0;               ///< [px]
  int maxval = 0;               ///< 1..65535; > 255 means 2 bytes per sample
  std::size_t data_offset = 0;  ///< [bytes] where the samples start
  [[nodiscard]] int bytes_per_sample() const { return maxval > 255 ? 2 : 1; }
  [[nodiscard]] std::size_t data_bytes() const {
    return static_cast<std::size_t>(width) * static_cast<std::size_t>(height) *
           static_cast<std::size_t>(bytes_per_sample());
  }
};

/// Parses the header of a PGM held in memory (`size` bytes: the whole file). 0 or -EINVAL with
/// a reason written into `reason` (NUL-terminated, truncated to `reason_size`).
int ParsePgm(const std::uint8_t* data, std::size_t size, PgmInfo* info, char* reason,
             std::size_t reason_size);

/// Reads `path` into `buffer` (capacity bytes; whole file) and parses it. 0, -errno, -EFBIG
/// (file larger than the buffer) or -EINVAL (malformed), reason as above. No allocation.
int ReadPgmFile(const char* path, std::uint8_t* buffer, std::size_t capacity,
                std::size_t* file_size, PgmInfo* info, char* reason, std::size_t reason_size);

/// Writes an 8-bit PGM (maxval 255) from rows with `stride` bytes; or a 16-bit one (maxval
/// 65535, big-endian on disk) from little-endian 16-bit rows when `bytes_per_sample` is 2.
/// 0 or -errno.
int WritePgm(const char* path, const std::uint8_t* pixels, int width, int height,
             std::ptrdiff_t stride, int bytes_per_sample);

}  // namespace tribors::camera
