#pragma once
/// ImagesSource: a sequence of PGM files through the FrameSource interface (`images:` URIs).
///
/// The target is a printf pattern with one integer conversion (`/data/image%04d.pgm`: frames are
/// the consecutive indices that exist, from `start_index`, or from 0 or 1 when not given), a
/// directory (every *.pgm in it, sorted by file name), or one file. The files are listed in
/// open(); all must have the first image's size (a different one is a frame-level error).
/// Frames come out as fast as possible, or at `rate_hz`; once, or looping. 8-bit files are
/// delivered as they are; 16-bit files are scaled to 8 bits by their maxval's bit depth (or
/// delivered as Grey16 when configured). frame_id is the file's index in the sequence (the
/// printf index for patterns); timestamp_ns is the steady clock at delivery.
/// start() allocates one file buffer; grab() reads with open/read into it: no heap allocation.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "drivers/camera/frame_source.hpp"

namespace tribors::camera {

struct ImagesOptions {
  double rate_hz = 0.0;  ///< [Hz] 0: as fast as possible
  bool loop = false;
  int start_index = -1;  ///< first printf index; -1: 0, or 1 when 0 does not exist
};

class ImagesSource final : public FrameSource {
 public:
  ImagesSource(std::string target, ImagesOptions options, std::string uri = {});
  ~ImagesSource() override;

  int open() override;
  int configure(StreamConfig& config, std::vector<std::string>* adjustments) override;
  int start() override;
  int grab(FrameSlot& slot, int timeout_ms) override;
  int stop() override;
  void close() override;

  /// [frames] in the sequence (after open()).
  [[nodiscard]] std::size_t size() const { return count_; }

 private:
  const char* PathOf(std::size_t i);  // into path_buffer_ for patterns
  std::string target_;
  ImagesOptions options_;
  bool pattern_ = false;
  int first_index_ = 0;
  std::size_t count_ = 0;
  std::vector<std::string> files_;  // directory or single file
  int maxval_ = 255;
  std::unique_ptr<std::uint8_t[]> file_buffer_;
  std::size_t file_capacity_ = 0;
  char path_buffer_[4096];
  std::size_t next_ = 0;
  std::uint64_t sequence_ = 0;
  std::uint64_t taken_ = 0;  ///< images taken since start(), good or bad (paces rate=)
  std::int64_t start_ns_ = 0;
};

/// Checks a printf pattern: exactly one %d-style conversion (flags 0/-, width), '%%' allowed.
bool IsIndexPattern(const std::string& pattern);

}  // namespace tribors::camera
