#pragma once
/// Feature logs (.trfl): what a verified real frame showed, for `tribors refine` (METHOD.md,
/// "Real probability models"). Written by `tribors detect --features LOG` (and, later, by the
/// cell service); several logs, from several runs, can be combined as long as they were made
/// with the same model (checked by the model's CRC-32 recorded in every log header).
///
/// One record per accepted frame: the frame's name, the verified pose, object and view class,
/// every extracted segment (up to kMaxLoggedSegments, longest first, as the trainer sees them)
/// and the one-to-one matches model edge -> segment. No pixels.
///
/// File layout (little-endian, every record 8-byte aligned):
///   FeatureLogHeader (128 bytes, CRC-32 over its first 124 bytes)
///   records: FeatureRecordHeader (fixed) + segments (4 x float32 each [px]) +
///            matches (2 x uint32 each: edge id, segment index), payload CRC-32 in the header.
/// The header's record count is updated after each record, but a reader goes by the file size,
/// so a killed writer's log reads up to its last complete record. A corrupt or truncated record
/// is an error naming the file, the record index and the byte offset (LoadFeatureLog); nothing
/// is silently skipped.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry/pose.hpp"
#include "core/triplet/triplet.hpp"

namespace tribors::tools {

inline constexpr std::uint32_t kFeatureLogVersion = 1;
inline constexpr int kMaxLoggedSegments = 512;

/// One logged frame, in memory.
struct FeatureFrame {
  std::string image;  ///< the frame's name (image path as given, or "frame <id>")
  std::uint64_t frame_id = 0;
  std::uint32_t object = 0;
  std::uint32_t view_class = 0;  ///< index within the object (as Result::view_class)
  Pose camera_from_model;        ///< the verified pose
  float score = 0;
  std::vector<Line2> segments;  ///< [px]
  struct Match {
    std::uint32_t edge = 0;     ///< model edge id
    std::uint32_t segment = 0;  ///< index into `segments`
  };
  std::vector<Match> matches;
};

/// What every log records about the model it was made with.
struct FeatureLogInfo {
  std::uint32_t model_crc = 0;  ///< CRC-32 of the whole .trbm file
  std::uint64_t model_bytes = 0;
  std::string model_name;  ///< the model file's name (for messages), up to 63 bytes
  int image_width = 0, image_height = 0;
};

/// Appends frames to a new log. Not copyable. Throws InputError naming the file on I/O errors.
class FeatureLogWriter {
 public:
  FeatureLogWriter(const std::string& path, const FeatureLogInfo& info);
  ~FeatureLogWriter();
  FeatureLogWriter(const FeatureLogWriter&) = delete;
  FeatureLogWriter& operator=(const FeatureLogWriter&) = delete;
  /// Writes one record and updates the header's count. Segments beyond kMaxLoggedSegments are
  /// an error (the caller keeps the longest ones).
  void Append(const FeatureFrame& frame);
  [[nodiscard]] std::uint64_t count() const { return count_; }

 private:
  int fd_ = -1;
  std::string path_;
  std::uint64_t count_ = 0;
  std::vector<std::uint8_t> buffer_;
};

struct FeatureLog {
  FeatureLogInfo info;
  std::vector<FeatureFrame> frames;
};

/// Reads a whole log. Throws InputError `file: record N at byte B: what is wrong` for a bad
/// header, a bad record (magic, sizes, CRC, edge/segment indices out of range) or a truncated
/// tail; `allow_truncated_tail` accepts a log whose last record is cut off (a killed writer)
/// and reports it through `notes` instead.
FeatureLog LoadFeatureLog(const std::string& path, bool allow_truncated_tail = true,
                          std::vector<std::string>* notes = nullptr);

}  // namespace tribors::tools
