#pragma once
/// Line segment extraction from an 8-bit grey frame of any stride.
///
/// Memory: everything is sized at construction for `max_width` x `max_height` and
/// `max_segments`; Detect() allocates nothing. A frame larger than the maximum is refused
/// (kImageTooLarge); more segments than `max_segments` is reported (kTooManySegments, the output
/// holds the strongest-first/first-found max_segments), never grown.
///
/// Orientation: each segment runs left to right (x2 > x1; top to bottom when vertical), and
/// `polarity` tells on which side of that direction the brighter region lies (segment.hpp).
/// Algorithm (segment_detector.cpp): integer smoothing and gradient, anchors on gradient ridges,
/// edge drawing along the ridges, least-squares splitting of chains into straight pieces,
/// sub-pixel refinement of each piece from gradient-maximum positions across the edge, end
/// points placed where the step across the line falls to half, merging of broken collinear
/// pieces, and an a-contrario test of gradient-direction alignment.

#include <cstdint>
#include <memory>
#include <string>

#include "core/fixed_vector.hpp"
#include "core/image.hpp"
#include "core/lines/segment.hpp"

namespace tribors {

struct SegmentDetectorOptions {
  int max_width = 1920;         ///< [px] largest frame Detect() accepts
  int max_height = 1200;        ///< [px]
  int max_segments = 4096;      ///< capacity of the output
  float min_length_px = 10.0f;  ///< [px] shorter segments are not reported
  // Further tuning parameters are implementation-defined and documented where declared.
  // Gradient levels are in grey levels of an ideal sharp step (internally |gx|+|gy| of the
  // integer 3x3 Sobel of the optionally smoothed frame: 64, 56 or 48 units per grey level
  // without, with light or with binomial smoothing).

  /// [grey levels] edge pixels need at least this step, or `noise_factor` times the frame's
  /// median gradient magnitude when that is higher (noisy frames).
  float min_gradient = 4.0f;
  /// [grey levels] an anchor (seed of an edge chain) exceeds both neighbours across the edge by
  /// this much, and has at least `anchor_factor` times the edge threshold.
  float anchor_margin = 1.0f;
  float anchor_factor = 1.5f;
  /// Edge threshold = max(min_gradient, noise_factor x median gradient magnitude of the frame);
  /// 0 disables the noise term.
  float noise_factor = 2.5f;
  /// Anchors are looked for on every k-th row (edges running vertically also on every k-th
  /// column); 1 tests every pixel.
  int anchor_scan_interval = 1;
  /// [px] a chain pixel further than this from the line being grown ends that line.
  float line_fit_tolerance_px = 1.0f;
  /// Broken pieces of one edge are merged when they have the same polarity, their directions
  /// differ by at most `merge_max_angle_deg` (more for short pieces, whose direction is less
  /// certain), the shorter one's end points lie within `merge_max_offset_px` of the longer
  /// one's line, the joint line fits both, and the gap between them is at most
  /// `merge_max_gap_px`. 0 for both gap options disables merging.
  float merge_max_angle_deg = 2.0f;
  float merge_max_offset_px = 1.0f;
  float merge_max_gap_px = 8.0f;
  /// [px] larger gaps, up to this, are closed too where the step across the line goes on
  /// through the gap (the chain broke in noise) at half strength or more.
  float merge_max_bridge_px = 24.0f;
  /// A-contrario validation: a segment is kept when its number of false alarms (the expected
  /// count of equally well gradient-aligned segments in a noise image of the same size) is at
  /// most 10^max_log10_nfa. Larger values keep more (and noisier) segments.
  float max_log10_nfa = 0.0f;
  /// [grey levels] segments with a smaller mean step across them are dropped.
  float min_contrast = 0.0f;
  /// Internal capacity for segment candidates before merging; 0 means 4 * max_segments.
  int max_candidates = 0;
  /// Smoothing before the 3x3 Sobel gradient: 0 none, 1 light ([1 6 1]/8 in x and y),
  /// 2 binomial ([1 2 1]/4 in x and y), -1 automatic: binomial when the frame shows noise (the
  /// median raw gradient is at least about half a grey level), none on clean frames. More
  /// smoothing finds weak edges in noise; less keeps thin structures (1-2 px) apart.
  int smoothing = -1;

  [[nodiscard]] bool IsValid(std::string* error) const;
};

enum class DetectStatus : std::uint8_t {
  kOk,
  kEmptyImage,       ///< null data or zero size
  kImageTooLarge,    ///< larger than max_width x max_height
  kTooManySegments,  ///< output capacity reached; output truncated
};

const char* ToString(DetectStatus s);

/// The last Detect()'s smoothed frame (valid until the next Detect() on the same detector), for
/// checks of edge evidence along predicted lines: `pixels[y * width + x]` is 16 x grey after the
/// frame's smoothing. `edge_step_grey` is the frame's edge threshold as the grey-level step of an
/// ideal sharp edge (options' min_gradient, or higher on noisy frames).
struct SmoothedFrame {
  const std::uint16_t* pixels = nullptr;
  int width = 0, height = 0;
  float edge_step_grey = 0;
  /// [px] Where pixels[0] lies in the coordinates the caller samples in: 0 for the detector,
  /// whose frame is the image it was given; a caller that gave it a part of a larger frame sets
  /// the part's corner (the recognizer's search region).
  int x0 = 0, y0 = 0;
};

class SegmentDetector {
 public:
  explicit SegmentDetector(const SegmentDetectorOptions& options);
  ~SegmentDetector();
  SegmentDetector(SegmentDetector&&) noexcept;
  SegmentDetector& operator=(SegmentDetector&&) noexcept;

  /// Clears `out` and fills it with the segments of `image`. `out` must have been built with a
  /// capacity of at least options.max_segments (it is the caller's preallocated buffer).
  /// A frame it refuses (empty, larger than the maximum) gives no segments, and a full output is
  /// truncated: the status says which, so it must not be ignored.
  [[nodiscard]] DetectStatus Detect(const ImageView& image, FixedVector<Segment>& out);

  [[nodiscard]] const SegmentDetectorOptions& options() const;

  /// Empty (no pixels) before the first Detect() and after one that found no usable frame.
  [[nodiscard]] SmoothedFrame smoothed() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace tribors
