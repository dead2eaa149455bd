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
///   records: FeatureRecordHeader (272 bytes) + segments (4 x float32 each [px]) +
///            matches (2 x uint32 each: edge id, segment index), payload CRC-32 in the header.
/// The header's record count (and with it the header CRC) is updated after each record with one
/// 16-byte pwrite, but a reader goes by the file size, so a killed writer's log reads up to its
/// last complete record. A corrupt or truncated record is an error naming the file, the record
/// index and the byte offset (LoadFeatureLog); nothing is silently skipped.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "core/geometry/pose.hpp"
#include "core/recognizer.hpp"
#include "core/triplet/triplet.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools {

inline constexpr std::uint32_t kFeatureLogVersion = 1;
inline constexpr int kMaxLoggedSegments = 512;
/// Model edge ids in a log must be below this (a sanity bound: no polyhedral part has that many
/// edges; `tribors refine` checks against the model's real edge count).
inline constexpr std::uint32_t kMaxLoggedEdgeId = 1u << 20;

// ---------------------------------------------------------------------------------------------
// On-disk layout (ABI, version 1)

inline constexpr char kFeatureLogMagic[8] = {'T', 'R', 'F', 'L', 'O', 'G', '\r', '\n'};
inline constexpr std::uint32_t kFeatureRecordMagic = 0x43455246u;  // "FREC" in file order

struct FeatureLogHeader {
  char magic[8];                      ///< kFeatureLogMagic
  std::uint32_t version;              ///< kFeatureLogVersion
  std::uint32_t header_bytes;         ///< sizeof(FeatureLogHeader): offset of record 0
  std::uint32_t record_header_bytes;  ///< sizeof(FeatureRecordHeader)
  std::uint32_t model_crc;            ///< CRC-32 of the whole .trbm file
  std::uint64_t model_bytes;          ///< [bytes] size of the .trbm file
  char model_name[64];                ///< NUL-terminated, NUL-padded
  std::uint32_t image_width;          ///< [px] of the calibration
  std::uint32_t image_height;         ///< [px]
  std::uint8_t reserved0[8];          ///< zero
  std::uint64_t record_count;         ///< records written (updated after each; may be stale)
  std::uint32_t reserved1;            ///< zero
  std::uint32_t header_crc;           ///< CRC-32 of bytes [0, 124)
};
static_assert(sizeof(FeatureLogHeader) == 128, "trfl header ABI");
static_assert(offsetof(FeatureLogHeader, record_count) == 112, "trfl header ABI");
static_assert(offsetof(FeatureLogHeader, header_crc) == 124, "trfl header ABI");
static_assert(std::is_trivially_copyable_v<FeatureLogHeader>);

/// One record = this header + segment_count FeatureLogSegment + match_count FeatureLogMatch.
struct FeatureRecordHeader {
  std::uint32_t magic;         ///< kFeatureRecordMagic
  std::uint32_t record_bytes;  ///< [bytes] the whole record, header included (a multiple of 8)
  std::uint64_t frame_id;
  /// The frame's name, NUL-terminated and NUL-padded; a longer name keeps its end (the file
  /// name), prefixed with "...".
  char image[128];
  std::uint32_t object;
  std::uint32_t view_class;
  double R[9];  ///< camera_from_model rotation, row-major
  double t[3];  ///< [m] camera_from_model translation
  float score;
  std::uint32_t segment_count;  ///< <= kMaxLoggedSegments
  std::uint32_t match_count;    ///< <= segment_count
  std::uint32_t payload_crc;    ///< CRC-32 of the segments and matches after this header
  std::uint32_t reserved;       ///< zero
  std::uint32_t header_crc;     ///< CRC-32 of bytes [0, 268)
};
static_assert(sizeof(FeatureRecordHeader) == 272, "trfl record header ABI");
static_assert(offsetof(FeatureRecordHeader, R) % 8 == 0, "trfl record header ABI");
static_assert(offsetof(FeatureRecordHeader, header_crc) == 268, "trfl record header ABI");
static_assert(std::is_trivially_copyable_v<FeatureRecordHeader>);

struct FeatureLogSegment {
  float x1, y1, x2, y2;  ///< [px]
};
struct FeatureLogMatch {
  std::uint32_t edge, segment;
};
static_assert(sizeof(FeatureLogSegment) == 16 && sizeof(FeatureLogMatch) == 8, "trfl ABI");
static_assert(std::is_trivially_copyable_v<FeatureLogSegment>);
static_assert(std::is_trivially_copyable_v<FeatureLogMatch>);

constexpr std::uint64_t FeatureRecordBytes(std::uint64_t segments, std::uint64_t matches) {
  return sizeof(FeatureRecordHeader) + segments * sizeof(FeatureLogSegment) +
         matches * sizeof(FeatureLogMatch);
}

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

/// What is wrong with a frame as a log record (empty when nothing): more than
/// kMaxLoggedSegments segments, an edge id >= kMaxLoggedEdgeId, a segment index out of range,
/// an edge or a segment matched twice, a non-finite or non-orthonormal pose, a non-finite score
/// or segment coordinate (as float32). The writer refuses and the reader rejects such records.
std::string FeatureFrameError(const FeatureFrame& frame);

/// The record of a recognizer's match: its pose, object, view class and score, the longest
/// kMaxLoggedSegments of `segments` (longest first, ties in extraction order, as the trainer keeps
/// them) and `matches` remapped to them; a match to a segment beyond those is dropped and counted
/// in `*dropped`. `order` and `index` are scratch of at least segments.size() entries; with them,
/// and with `out`'s vectors reserved to kMaxLoggedSegments and its image to image.size() bytes,
/// nothing is allocated (the cell fills one record per match in its loop).
void FillFeatureFrame(std::string_view image, std::uint64_t frame_id, const Result& r,
                      std::span<const Segment> segments, std::span<const EdgeMatch> matches,
                      std::span<std::uint32_t> order, std::span<std::uint32_t> index,
                      FeatureFrame* out, int* dropped);

/// An I/O error of a FeatureLogWriter (an InputError naming the file), with its errno: the cell
/// treats a full disk (ENOSPC, EDQUOT, EFBIG) as a runtime condition, not a config error.
class FeatureLogIoError : public InputError {
 public:
  FeatureLogIoError(const std::string& what, int error) : InputError(what), error_(error) {}
  [[nodiscard]] int error() const { return error_; }

 private:
  int error_;
};

/// Appends frames to a new log (created or truncated). Not copyable. Throws FeatureLogIoError
/// naming the file on I/O errors (InputError for bad frames); after a failed write the writer is
/// closed.
class FeatureLogWriter {
 public:
  FeatureLogWriter(const std::string& path, const FeatureLogInfo& info);
  ~FeatureLogWriter();
  FeatureLogWriter(const FeatureLogWriter&) = delete;
  FeatureLogWriter& operator=(const FeatureLogWriter&) = delete;
  /// Writes one record (one write()) and updates the header's count. Segments beyond
  /// kMaxLoggedSegments are an error (the caller keeps the longest ones), as is any other
  /// FeatureFrameError; nothing is written then. The image name is truncated to 127 bytes.
  void Append(const FeatureFrame& frame);
  /// Closes the file (the destructor does too, ignoring errors). Throws InputError on failure.
  void Close();
  [[nodiscard]] std::uint64_t count() const { return count_; }

 private:
  int fd_ = -1;
  std::string path_;
  std::uint64_t count_ = 0;
  std::vector<std::uint8_t> buffer_;
  FeatureLogHeader header_{};
};

struct FeatureLog {
  FeatureLogInfo info;
  std::vector<FeatureFrame> frames;
};

/// Reads a whole log. Throws InputError `file: record N at byte B: what is wrong` for a bad
/// header, a bad record (magic, sizes, CRC, edge/segment indices out of range) or a truncated
/// tail; `allow_truncated_tail` accepts a log whose last record is cut off (a killed writer)
/// and reports it through `notes` instead.
/// A header record count that differs from the records found (a writer killed between the
/// record and the count update) is a note, not an error; a count larger than the records found
/// counts as a truncated tail.
FeatureLog LoadFeatureLog(const std::string& path, bool allow_truncated_tail = true,
                          std::vector<std::string>* notes = nullptr);

/// Drops every frame that repeats an earlier one of `logs` record for record (the same image
/// name, pose, segments and matches: one image run through `detect --features` twice, into two
/// logs, or a log that repeats a record), so that `refine` counts each frame once; adds one note
/// per log that lost frames (`paths[i]`, the first repeat and the one it repeats). Returns how
/// many were dropped. Frames of different images, or cell frames of the same id from two runs,
/// differ in their segments and are all kept.
std::size_t DropRepeatedFrames(std::vector<FeatureLog>* logs, const std::vector<std::string>& paths,
                               std::vector<std::string>* notes);

/// Reads several logs (LoadFeatureLog each) that must have been made with the same model (CRC
/// and size) and image size; otherwise throws InputError naming both files and both models.
std::vector<FeatureLog> LoadFeatureLogs(const std::vector<std::string>& paths,
                                        bool allow_truncated_tail = true,
                                        std::vector<std::string>* notes = nullptr);

}  // namespace tribors::tools
