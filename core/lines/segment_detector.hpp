#pragma once
/// Line segment extraction from an 8-bit grey frame of any stride.
///
/// Memory: everything is sized at construction for `max_width` x `max_height` and
/// `max_segments`; Detect() allocates nothing. A frame larger than the maximum is refused
/// (kImageTooLarge); more segments than `max_segments` is reported (kTooManySegments, the output
/// holds the strongest-first/first-found max_segments), never grown.

#include <cstdint>
#include <memory>
#include <string>

#include "core/fixed_vector.hpp"
#include "core/image.hpp"
#include "core/lines/segment.hpp"

namespace tribors {

struct SegmentDetectorOptions {
  int max_width = 1920;    ///< [px] largest frame Detect() accepts
  int max_height = 1200;   ///< [px]
  int max_segments = 4096; ///< capacity of the output
  float min_length_px = 10.0f;  ///< [px] shorter segments are not reported
  // Further tuning parameters are implementation-defined and documented where declared.

  [[nodiscard]] bool IsValid(std::string* error) const;
};

enum class DetectStatus : std::uint8_t {
  kOk,
  kEmptyImage,       ///< null data or zero size
  kImageTooLarge,    ///< larger than max_width x max_height
  kTooManySegments,  ///< output capacity reached; output truncated
};

const char* ToString(DetectStatus s);

class SegmentDetector {
 public:
  explicit SegmentDetector(const SegmentDetectorOptions& options);
  ~SegmentDetector();
  SegmentDetector(SegmentDetector&&) noexcept;
  SegmentDetector& operator=(SegmentDetector&&) noexcept;

  /// Clears `out` and fills it with the segments of `image`. `out` must have been built with a
  /// capacity of at least options.max_segments (it is the caller's preallocated buffer).
  DetectStatus Detect(const ImageView& image, FixedVector<Segment>& out);

  [[nodiscard]] const SegmentDetectorOptions& options() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace tribors
