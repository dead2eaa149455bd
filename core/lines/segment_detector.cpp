// Line segment extraction: EDLines-like, integer per-pixel stages, fixed memory.
//
// Stages of Detect():
//  1. One streaming pass over the frame, all in 16-bit integers: optional smoothing (binomial
//     [1 2 1]^2 or light [1 6 1]^2; automatic: only when a sparse raw-gradient sample shows
//     noise), the 3x3 Sobel derivative of the smoothed frame, the magnitude |gx|+|gy| and the
//     dominant direction per pixel. The median magnitude of every 8th row is the noise level;
//     the edge threshold is the larger of `min_gradient` and `noise_factor` times that median.
//  2. Anchors: pixels on a gradient ridge (exceeding both neighbours across the edge by a
//     margin), found with a vectorized mask and a sparse scan, in raster order.
//  3. Edge drawing: from each anchor the ridge is followed in both directions (the best of the
//     three pixels ahead, turning where the dominant direction changes), until the magnitude
//     drops below the edge threshold or a pixel of an earlier chain is reached.
//  4. Each chain is cut into straight pieces by growing a total-least-squares line (exact
//     integer moments) while chain pixels stay within `line_fit_tolerance_px`.
//  5. Pieces as long as a reported segment are refined: across the edge (along the image axis
//     closest to the normal) the gradient-magnitude maximum near the line is located to
//     sub-pixel precision with a parabola through three samples, and a magnitude-weighted line
//     is fitted to those points, with one outlier pass. Polarity comes from the smoothed frame
//     on both sides of the line. Shorter pieces keep their chain line (they only matter when
//     merged).
//  6. Pieces of one broken edge are merged: same bright side, directions within
//     `merge_max_angle_deg` (plus what a short piece's direction can be off by), the shorter
//     piece's ends within `merge_max_offset_px` of the longer's line, a small joint-fit residual,
//     and a gap of at most `merge_max_gap_px`, or of at most `merge_max_bridge_px` where the step
//     across the line persists through the gap. End points are looked up in two grids.
//  7. Validation: the a-contrario test of EDLines/LSD. At 1 px steps along the segment, count
//     the pixels whose gradient direction agrees with the bright-side normal to within
//     p * 180 degrees for p = 1/8, 1/16, 1/32; keep the segment when
//     (W H)^2 * 3 * P[Binomial(n, p) >= k] <= 10^max_log10_nfa for one of them. Only directions
//     count, not magnitudes, so low-contrast edges that are straight and consistent survive
//     while noise does not.
//  8. End points: each end is moved along the line to where the step across it (smoothed frame,
//     bilinear, 1 px to either side) falls to half of its value just inside; a single low
//     sample in noise does not end it. The contrast is the mean step 2.5 px to either side.
//
// Every buffer is sized in the constructor for max_width x max_height; Detect() allocates
// nothing. Internal row stride is the frame width.
#include "core/lines/segment_detector.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <numbers>
#include <vector>

namespace tribors {

namespace {

constexpr std::uint8_t kHorizontal = 1;  // the edge runs horizontally: |gy| > |gx|
constexpr std::uint8_t kEdge = 2;        // pixel belongs to a chain already

/// Magnitude units per grey level of an ideal sharp step, per smoothing kind: the smoothed
/// frame is 16 x grey, and the Sobel derivative (vertical sum 4) of a unit step, after the
/// horizontal smoothing kernel k, peaks at (k * [-1 0 1]) = 1 (none), 7/8 ([1 6 1]/8) or 3/4
/// ([1 2 1]/4).
constexpr int kUnitsPerGrey[3] = {64, 56, 48};

/// Automatic smoothing: frames whose raw Sobel magnitude has a median of at least this (about
/// half a grey level of noise) are smoothed (binomial); cleaner ones are not, which keeps thin
/// structures apart.
constexpr int kAutoSmoothRawMedian = 2;

constexpr int kHistBins = 4096;  // magnitude >> 3
constexpr int kHistShift = 3;

struct EdgePoint {
  float x, y, w;
};

struct Candidate {
  double sw, sx, sy, sxx, sxy, syy;  // weighted moments of the sub-pixel edge points
  float x1, y1, x2, y2;              // end points, in the direction (ux, uy)
  float ux, uy;                      // unit direction
  float contrast;                    // [grey levels]
  float angle;                       // [rad] of the undirected line, in [0, pi)
  float len;                         // [px] |(x2, y2) - (x1, y1)| (kept by the merge pass)
  std::int8_t polarity;              // +1: brighter on the left of (ux, uy), i.e. along (uy, -ux)
  bool alive;
};

struct Line {
  double cx = 0, cy = 0;  // a point (the centroid)
  double ux = 1, uy = 0;  // unit direction
};

/// End points of the candidates in a grid of square cells, stored cell by cell (a counting
/// sort), for the merge pass. Sized once; Build() and the queries allocate nothing.
struct EndGrid {
  struct Entry {
    float x, y;    // the end point
    float nx, ny;  // the candidate's bright-side normal
    float len;     // the candidate's length
    std::uint32_t cand;
  };
  std::vector<std::uint32_t> start;  // first entry of each cell; one more at the end
  std::vector<std::uint32_t> fill;
  std::vector<Entry> entries;
  int max_w = 0, max_h = 0;  // cells
  int gw = 0, gh = 0;
  float inv = 1.0f;  // 1 / cell size

  void Allocate(int width, int height, float min_cell, std::size_t max_entries) {
    max_w = static_cast<int>(static_cast<float>(width) / min_cell) + 2;
    max_h = static_cast<int>(static_cast<float>(height) / min_cell) + 2;
    start.assign(static_cast<std::size_t>(max_w) * max_h + 1, 0);
    fill.assign(static_cast<std::size_t>(max_w) * max_h, 0);
    entries.assign(max_entries, {});
  }
  [[nodiscard]] std::size_t CellOf(float x, float y) const {
    const int cx = std::clamp(static_cast<int>(x * inv), 0, gw - 1);
    const int cy = std::clamp(static_cast<int>(y * inv), 0, gh - 1);
    return static_cast<std::size_t>(cy) * gw + cx;
  }
  /// The 2x2 cells that hold every point within one cell size of (x, y).
  void Block(float x, float y, int* x0, int* y0, int* x1, int* y1) const {
    // floor(v) for v >= -1 without a libm call: truncate v + 1, subtract 1.
    *x0 = std::clamp(static_cast<int>(x * inv + 0.5f) - 1, 0, gw - 1);
    *y0 = std::clamp(static_cast<int>(y * inv + 0.5f) - 1, 0, gh - 1);
    *x1 = std::min(*x0 + 1, gw - 1);
    *y1 = std::min(*y0 + 1, gh - 1);
  }
};

/// Total least squares line from (weighted) central moments.
inline bool FitFromMoments(double sw, double sx, double sy, double sxx, double sxy, double syy,
                           Line* line, double* mean_sq_residual) {
  if (sw <= 0) return false;
  const double mx = sx / sw, my = sy / sw;
  const double cxx = sxx / sw - mx * mx;
  const double cxy = sxy / sw - mx * my;
  const double cyy = syy / sw - my * my;
  const double half_diff = 0.5 * (cxx - cyy);
  const double root = std::sqrt(half_diff * half_diff + cxy * cxy);
  const double lmax = 0.5 * (cxx + cyy) + root;
  const double lmin = 0.5 * (cxx + cyy) - root;
  // Eigenvector of lmax: (cxy, lmax - cxx) or (lmax - cyy, cxy); take the better conditioned.
  double ax = cxy, ay = lmax - cxx;
  double bx = lmax - cyy, by = cxy;
  double na = ax * ax + ay * ay, nb = bx * bx + by * by;
  double ux, uy;
  if (na >= nb) {
    if (na <= 0) {  // isotropic or a single point: any direction
      ux = 1, uy = 0;
    } else {
      const double inv = 1.0 / std::sqrt(na);
      ux = ax * inv, uy = ay * inv;
    }
  } else {
    const double inv = 1.0 / std::sqrt(nb);
    ux = bx * inv, uy = by * inv;
  }
  line->cx = mx, line->cy = my, line->ux = ux, line->uy = uy;
  if (mean_sq_residual) *mean_sq_residual = std::max(0.0, lmin);
  return true;
}

/// Nearest integer (halves away from zero do not matter here); no libm call.
inline int RoundToInt(double v) {
  const int i = static_cast<int>(v + 0.5);
  return (static_cast<double>(i) > v + 0.5) ? i - 1 : i;  // truncation rounds negatives up
}

inline float Length(float dx, float dy) {
  return std::sqrt(dx * dx + dy * dy);
}

inline float AngleOf(float ux, float uy) {
  float a = std::atan2(uy, ux);
  if (a < 0) a += std::numbers::pi_v<float>;
  if (a >= std::numbers::pi_v<float>) a -= std::numbers::pi_v<float>;
  return a;
}

}  // namespace

bool SegmentDetectorOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* what) {
    if (error) *error = what;
    return false;
  };
  if (max_width < 8 || max_height < 8)
    return fail("max_width and max_height must be at least 8 px");
  if (max_width > 16384 || max_height > 16384)
    return fail("max_width and max_height must be at most 16384 px");
  if (max_segments < 1) return fail("max_segments must be at least 1");
  if (!(min_length_px >= 2.0f) || !(min_length_px <= 10000.0f))
    return fail("min_length_px must be in [2, 10000]");
  if (!(min_gradient > 0.0f) || !(min_gradient <= 255.0f))
    return fail("min_gradient must be in (0, 255] grey levels");
  if (!(anchor_margin >= 0.0f) || !(anchor_margin <= 255.0f))
    return fail("anchor_margin must be in [0, 255] grey levels");
  if (!(anchor_factor >= 1.0f) || !(anchor_factor <= 16.0f))
    return fail("anchor_factor must be in [1, 16]");
  if (!(noise_factor >= 0.0f) || !(noise_factor <= 100.0f))
    return fail("noise_factor must be in [0, 100]");
  if (anchor_scan_interval < 1 || anchor_scan_interval > 16)
    return fail("anchor_scan_interval must be in [1, 16]");
  if (!(line_fit_tolerance_px >= 0.5f) || !(line_fit_tolerance_px <= 5.0f))
    return fail("line_fit_tolerance_px must be in [0.5, 5]");
  if (!(merge_max_angle_deg >= 0.0f) || !(merge_max_angle_deg <= 30.0f))
    return fail("merge_max_angle_deg must be in [0, 30]");
  if (!(merge_max_offset_px >= 0.0f) || !(merge_max_offset_px <= 10.0f))
    return fail("merge_max_offset_px must be in [0, 10]");
  if (!(merge_max_gap_px >= 0.0f) || !(merge_max_gap_px <= 100.0f))
    return fail("merge_max_gap_px must be in [0, 100]");
  if (!(merge_max_bridge_px >= 0.0f) || !(merge_max_bridge_px <= 200.0f))
    return fail("merge_max_bridge_px must be in [0, 200]");
  if (!std::isfinite(max_log10_nfa) || max_log10_nfa < -100.0f || max_log10_nfa > 100.0f)
    return fail("max_log10_nfa must be finite, in [-100, 100]");
  if (!(min_contrast >= 0.0f) || !(min_contrast <= 255.0f))
    return fail("min_contrast must be in [0, 255] grey levels");
  if (max_candidates < 0) return fail("max_candidates must be >= 0 (0: 4 * max_segments)");
  if (smoothing < -1 || smoothing > 2)
    return fail("smoothing must be -1 (automatic), 0 (none), 1 (light) or 2 (binomial)");
  return true;
}

const char* ToString(DetectStatus s) {
  switch (s) {
    case DetectStatus::kOk:
      return "ok";
    case DetectStatus::kEmptyImage:
      return "empty image";
    case DetectStatus::kImageTooLarge:
      return "image too large";
    case DetectStatus::kTooManySegments:
      return "too many segments";
  }
  return "unknown";
}

struct SegmentDetector::State {
  SegmentDetectorOptions opt;

  // Per-pixel planes, allocated for max_width x max_height; the current frame uses width w as
  // row stride.
  std::vector<std::uint16_t> smooth;   // 3x3 binomial sum (16 x grey)
  std::vector<std::uint16_t> mag;      // |gx| + |gy| of the Sobel of `smooth`; 0 on the border
  std::vector<std::uint8_t> flags;     // kHorizontal | kEdge
  std::vector<std::uint16_t> hrows;    // 3 rows of the horizontal smoothing pass
  std::vector<std::uint8_t> mask;      // one row of anchor flags (+8 bytes of padding)
  std::vector<std::uint32_t> hist;     // magnitude histogram
  std::vector<std::uint32_t> anchors;  // raster order
  std::vector<std::uint32_t> walk_a, walk_b, chain;
  std::vector<EdgePoint> points;
  std::vector<Candidate> cands;
  std::vector<std::uint32_t> parent;  // merge forest over the candidates
  EndGrid near_grid;                  // all candidates, cells of the gap reach
  EndGrid far_grid;  // all candidates, cells of the bridge reach (queried by long ones)
  std::vector<double> log10_fact;  // log10(i!) up to the longest possible segment

  std::size_t max_anchors = 0, max_walk = 0, max_cands = 0;
  bool overflow = false;
  bool smoothed_valid = false;  // `smooth` holds the current frame
  std::size_t num_cands = 0;

  // Current frame.
  int w = 0, h = 0;
  int edge_thr = 0, anchor_thr = 0, anchor_margin = 0;
  int smoothing = 2;           // in use for this frame (0, 1, 2)
  float merge_cos = 1.0f;      // cos(merge_max_angle_deg)
  float min_piece_len = 8.0f;  // [px] shortest chain piece that becomes a candidate

  explicit State(const SegmentDetectorOptions& o) : opt(o) {
    const std::size_t n = static_cast<std::size_t>(std::max(o.max_width, 8)) *
                          static_cast<std::size_t>(std::max(o.max_height, 8));
    smooth.assign(n, 0);
    mag.assign(n, 0);
    flags.assign(n, 0);
    hrows.assign(3 * static_cast<std::size_t>(std::max(o.max_width, 8)), 0);
    mask.assign(static_cast<std::size_t>(std::max(o.max_width, 8)) + 16, 0);
    hist.assign(kHistBins, 0);
    max_anchors = n / 2 + 16;
    anchors.assign(max_anchors, 0);
    merge_cos = std::cos(o.merge_max_angle_deg * std::numbers::pi_v<float> / 180.0f);
    max_walk = 8 * static_cast<std::size_t>(o.max_width + o.max_height);
    walk_a.assign(max_walk, 0);
    walk_b.assign(max_walk, 0);
    chain.assign(2 * max_walk + 1, 0);
    points.assign(static_cast<std::size_t>(std::max(o.max_width, o.max_height)) + 8, {});
    max_cands = o.max_candidates > 0 ? static_cast<std::size_t>(o.max_candidates)
                                     : 4 * static_cast<std::size_t>(std::max(o.max_segments, 1));
    cands.assign(max_cands, {});
    parent.assign(max_cands, 0);
    // Cells are at least 4 px wide.
    near_grid.Allocate(o.max_width, o.max_height, 4.0f, 2 * max_cands);
    far_grid.Allocate(o.max_width, o.max_height, 4.0f, 2 * max_cands);
    const int max_len = static_cast<int>(std::hypot(o.max_width, o.max_height)) + 8;
    log10_fact.assign(static_cast<std::size_t>(max_len) + 2, 0.0);
    for (std::size_t i = 1; i < log10_fact.size(); ++i)
      log10_fact[i] = log10_fact[i - 1] + std::log10(static_cast<double>(i));
  }

  // ---- stage 1 -------------------------------------------------------------------------------
  /// Horizontal pass of the smoothing for row y (see SegmentDetectorOptions::smoothing); the
  /// vertical pass below brings every kernel to the scale 16 x grey.
  void HorizontalRow(const ImageView& img, int y, std::uint16_t* dst) const {
    const std::uint8_t* src = img.row(y);
    const int W = w;
    switch (smoothing) {
      case 0:
        for (int x = 0; x < W; ++x)
          dst[x] = static_cast<std::uint16_t>(4 * src[x]);
        return;
      case 1:
        dst[0] = static_cast<std::uint16_t>(7 * src[0] + src[1]);
        for (int x = 1; x < W - 1; ++x)
          dst[x] = static_cast<std::uint16_t>(src[x - 1] + 6 * src[x] + src[x + 1]);
        dst[W - 1] = static_cast<std::uint16_t>(src[W - 2] + 7 * src[W - 1]);
        return;
      default:
        dst[0] = static_cast<std::uint16_t>(3 * src[0] + src[1]);
        for (int x = 1; x < W - 1; ++x)
          dst[x] = static_cast<std::uint16_t>(src[x - 1] + 2 * src[x] + src[x + 1]);
        dst[W - 1] = static_cast<std::uint16_t>(src[W - 2] + 3 * src[W - 1]);
        return;
    }
  }

  void SmoothRow(int y, const std::uint16_t* a, const std::uint16_t* b, const std::uint16_t* c) {
    std::uint16_t* __restrict dst = smooth.data() + static_cast<std::size_t>(y) * w;
    switch (smoothing) {
      case 0:  // 4 x grey -> 16 x grey
        for (int x = 0; x < w; ++x)
          dst[x] = static_cast<std::uint16_t>(4 * b[x]);
        return;
      case 1:  // [1 6 1] x [1 6 1] = 64 x grey -> 16 x grey, rounded
        for (int x = 0; x < w; ++x)
          dst[x] = static_cast<std::uint16_t>((a[x] + 6 * b[x] + c[x] + 2) >> 2);
        return;
      default:  // [1 2 1] x [1 2 1] = 16 x grey
        for (int x = 0; x < w; ++x)
          dst[x] = static_cast<std::uint16_t>(a[x] + 2 * b[x] + c[x]);
        return;
    }
  }

  void GradientRow(int y) {
    const int W = w;
    std::uint16_t* __restrict m = mag.data() + static_cast<std::size_t>(y) * W;
    std::uint8_t* __restrict f = flags.data() + static_cast<std::size_t>(y) * W;
    if (y == 0 || y == h - 1) {
      std::memset(m, 0, sizeof(std::uint16_t) * W);
      std::memset(f, 0, W);
      return;
    }
    const std::int16_t* s0 =
        reinterpret_cast<const std::int16_t*>(smooth.data() + static_cast<std::size_t>(y - 1) * W);
    const std::int16_t* s1 = s0 + W;
    const std::int16_t* s2 = s1 + W;
    m[0] = 0, f[0] = 0, m[W - 1] = 0, f[W - 1] = 0;
    for (int x = 1; x < W - 1; ++x) {
      // Values are <= 4080, so every intermediate fits in 16 bits.
      const std::int16_t gx = static_cast<std::int16_t>(
          (s0[x + 1] - s0[x - 1]) + 2 * (s1[x + 1] - s1[x - 1]) + (s2[x + 1] - s2[x - 1]));
      const std::int16_t gy = static_cast<std::int16_t>((s2[x - 1] + 2 * s2[x] + s2[x + 1]) -
                                                        (s0[x - 1] + 2 * s0[x] + s0[x + 1]));
      const std::int16_t ax = static_cast<std::int16_t>(gx < 0 ? -gx : gx);
      const std::int16_t ay = static_cast<std::int16_t>(gy < 0 ? -gy : gy);
      m[x] = static_cast<std::uint16_t>(ax + ay);
      f[x] = static_cast<std::uint8_t>(ay > ax ? kHorizontal : 0);
    }
  }

  /// Median of the plain 3x3 Sobel |gx|+|gy| of the raw frame on a sparse sample (every 16th
  /// row, every 4th column): about 4 per grey level of noise.
  int RawNoiseMedian(const ImageView& img) {
    std::fill(hist.begin(), hist.end(), 0u);
    std::uint32_t total = 0;
    for (int y = 8; y < h - 1; y += 16) {
      const std::uint8_t* r0 = img.row(y - 1);
      const std::uint8_t* r1 = img.row(y);
      const std::uint8_t* r2 = img.row(y + 1);
      for (int x = 1; x < w - 1; x += 4) {
        const int gx =
            (r0[x + 1] - r0[x - 1]) + 2 * (r1[x + 1] - r1[x - 1]) + (r2[x + 1] - r2[x - 1]);
        const int gy = (r2[x - 1] + 2 * r2[x] + r2[x + 1]) - (r0[x - 1] + 2 * r0[x] + r0[x + 1]);
        ++hist[static_cast<std::size_t>(std::abs(gx) + std::abs(gy))];  // <= 2040
        ++total;
      }
    }
    std::uint32_t acc = 0;
    for (int i = 0; i < kHistBins; ++i) {
      acc += hist[static_cast<std::size_t>(i)];
      if (2 * acc >= total && total > 0) return i;
    }
    return 0;
  }

  void GradientPass(const ImageView& img) {
    const int W = w, H = h;
    std::uint16_t* rows[3] = {hrows.data(), hrows.data() + W, hrows.data() + 2 * W};
    // Row r of the horizontal pass lives in rows[r % 3].
    HorizontalRow(img, 0, rows[0]);
    std::fill(hist.begin(), hist.end(), 0u);
    for (int y = 0; y < H; ++y) {
      // rows[(y + 1) % 3] held row y - 2, which is no longer needed.
      if (y + 1 <= H - 1) HorizontalRow(img, y + 1, rows[(y + 1) % 3]);
      // Smoothed row y needs horizontal rows y-1, y, y+1 (replicated at the borders).
      const std::uint16_t* a = rows[(y == 0 ? 0 : y - 1) % 3];
      const std::uint16_t* b = rows[y % 3];
      const std::uint16_t* c = rows[(y + 1 <= H - 1 ? y + 1 : y) % 3];
      SmoothRow(y, a, b, c);
      // Gradient row y-1 needs smoothed rows y-2, y-1, y.
      if (y >= 1) {
        GradientRow(y - 1);
        if (((y - 1) & 7) == 4) {
          const std::uint16_t* m = mag.data() + static_cast<std::size_t>(y - 1) * W;
          for (int x = 1; x < W - 1; x += 2)
            ++hist[m[x] >> kHistShift];
        }
      }
    }
    GradientRow(H - 1);
  }

  /// Median magnitude (in magnitude units) from the row-sampled histogram.
  int MedianMagnitude() const {
    std::uint64_t total = 0;
    for (std::uint32_t v : hist)
      total += v;
    if (total == 0) return 0;
    std::uint64_t acc = 0;
    for (int i = 0; i < kHistBins; ++i) {
      acc += hist[i];
      if (2 * acc >= total) return (i << kHistShift) + (1 << (kHistShift - 1));
    }
    return 0;
  }

  // ---- stage 2 -------------------------------------------------------------------------------
  std::size_t FindAnchors() {
    const int W = w, H = h;
    const int k = opt.anchor_scan_interval;
    std::size_t n = 0;
    const int thr = anchor_thr, margin = anchor_margin;
    std::uint8_t* __restrict mk = mask.data();
    for (int y = 2; y < H - 2; ++y) {
      const std::uint16_t* m = mag.data() + static_cast<std::size_t>(y) * W;
      const std::uint16_t* mu = m - W;
      const std::uint16_t* md = m + W;
      const std::uint8_t* f = flags.data() + static_cast<std::size_t>(y) * W;
      // Branch-free, 16-bit lanes: magnitudes are <= 32640 and the margin <= 12240, so the
      // sums below cannot overflow.
      const std::uint16_t t16 = static_cast<std::uint16_t>(thr);
      const std::uint16_t g16 = static_cast<std::uint16_t>(margin);
      for (int x = 2; x < W - 2; ++x) {
        const std::uint16_t v = m[x];
        const std::uint16_t sel = static_cast<std::uint16_t>(-(f[x] & kHorizontal));
        const std::uint16_t a = static_cast<std::uint16_t>(
            (mu[x] & sel) | (m[x - 1] & static_cast<std::uint16_t>(~sel)));
        const std::uint16_t b = static_cast<std::uint16_t>(
            (md[x] & sel) | (m[x + 1] & static_cast<std::uint16_t>(~sel)));
        // A step that falls between two pixels gives them equal magnitudes: the first of the
        // two (a tie on its b side) is the anchor, so that a sharp edge on the pixel grid has
        // one (it had none: no segment on a noise-free rendered or synthetic edge).
        mk[x] = static_cast<std::uint8_t>((v >= t16) & (v >= static_cast<std::uint16_t>(a + g16)) &
                                          ((v >= static_cast<std::uint16_t>(b + g16)) | (v == b)));
      }
      mk[0] = mk[1] = 0;
      mk[W - 2] = mk[W - 1] = 0;
      std::memset(mk + W, 0, 8);
      const bool full_row = (y % k) == 0;
      auto take = [&](int x) {
        if (!full_row && !((f[x] & kHorizontal) && (x % k) == 0)) return;
        if (n < max_anchors) anchors[n++] = static_cast<std::uint32_t>(y * W + x);
      };
      // Sparse scan, 8 mask bytes at a time.
      for (int x0 = 0; x0 < W; x0 += 8) {
        std::uint64_t word;
        std::memcpy(&word, mk + x0, 8);
        if (word == 0) continue;
        if constexpr (std::endian::native == std::endian::little) {
          while (word) {
            take(x0 + (std::countr_zero(word) >> 3));
            word &= word - 1;
          }
        } else {
          for (int b = 0; b < 8; ++b)
            if (mk[x0 + b]) take(x0 + b);
        }
      }
    }
    return n;
  }

  // ---- stage 3 -------------------------------------------------------------------------------
  /// Follows the ridge from `start` (already marked) with initial step (sx, sy) (one of them 0).
  /// Writes the pixels (packed x | y << 16) to `out`; returns their number (start excluded).
  std::size_t Walk(std::uint32_t start, int sx, int sy, std::uint32_t* out) {
    const int W = w;
    const int thr = edge_thr;
    const std::uint16_t* M = mag.data();
    std::uint8_t* F = flags.data();
    int p = static_cast<int>(start);
    // Packed coordinates x | y << 16 of p, updated with the steps (no division per pixel).
    std::uint32_t xy =
        static_cast<std::uint32_t>(p % W) | (static_cast<std::uint32_t>(p / W) << 16);
    std::size_t n = 0;
    // Last step (dx, dy); used to choose the way on when the edge orientation changes.
    int ldx = sx, ldy = sy;
    while (n < max_walk) {
      // Along the edge one step (`along`), then the best of the three pixels across it.
      const bool hor = (F[p] & kHorizontal) != 0;
      int along_sign = hor ? ldx : ldy;
      const int across = hor ? W : 1;
      if (along_sign == 0) {
        // The orientation changed: go on to the side with the stronger neighbours.
        const int unit = hor ? 1 : W;
        const int l = std::max({M[p - unit - across], M[p - unit], M[p - unit + across]});
        const int r = std::max({M[p + unit - across], M[p + unit], M[p + unit + across]});
        along_sign = l > r ? -1 : 1;
      }
      const int c = p + (hor ? along_sign : along_sign * W);
      const int a = M[c - across], b = M[c], d = M[c + across];
      const int off = (a > b && a >= d) ? -1 : ((d > b && d > a) ? 1 : 0);
      const int q = c + off * across;
      ldx = hor ? along_sign : off;
      ldy = hor ? off : along_sign;
      xy = static_cast<std::uint32_t>(static_cast<int>(xy) + ldx + ldy * 65536);
      if (M[q] < thr || (F[q] & kEdge)) break;
      F[q] |= kEdge;
      out[n++] = xy;
      p = q;
    }
    return n;
  }

  // ---- stage 4 and 5 -------------------------------------------------------------------------
  float SampleSmooth(float x, float y) const {
    x = std::clamp(x, 0.0f, static_cast<float>(w - 1) - 1e-3f);
    y = std::clamp(y, 0.0f, static_cast<float>(h - 1) - 1e-3f);
    const int ix = static_cast<int>(x), iy = static_cast<int>(y);
    const float fx = x - static_cast<float>(ix), fy = y - static_cast<float>(iy);
    const std::uint16_t* r0 = smooth.data() + static_cast<std::size_t>(iy) * w + ix;
    const std::uint16_t* r1 = r0 + w;
    const float top = static_cast<float>(r0[0]) + fx * static_cast<float>(r0[1] - r0[0]);
    const float bot = static_cast<float>(r1[0]) + fx * static_cast<float>(r1[1] - r1[0]);
    return top + fy * (bot - top);
  }

  /// Step across the line at parameter t: S(p + h nb) - S(p - h nb).
  float StepAt(const Line& L, float t, float nbx, float nby, float hdist) const {
    const float px = static_cast<float>(L.cx) + t * static_cast<float>(L.ux);
    const float py = static_cast<float>(L.cy) + t * static_cast<float>(L.uy);
    return SampleSmooth(px + hdist * nbx, py + hdist * nby) -
           SampleSmooth(px - hdist * nbx, py - hdist * nby);
  }

  bool Inside(float x, float y, float margin) const {
    return x >= margin && y >= margin && x <= static_cast<float>(w - 1) - margin &&
           y <= static_cast<float>(h - 1) - margin;
  }

  /// Moves the end at parameter `t_end` (outward direction `sign`) to where the step across
  /// the line falls to half of its value just inside; `t_other` is the other end.
  float RefineEnd(const Line& L, float t_end, float t_other, int sign, float nbx, float nby) const {
    constexpr float kH = 1.0f;         // [px] half distance of the step samples
    constexpr float kStep = 0.5f;      // [px] search step
    constexpr float kInside = 2.0f;    // [px] search starts this far inside
    constexpr float kOutside = 12.0f;  // [px] and ends at most this far outside
    const float len = std::fabs(t_end - t_other);
    const float s = static_cast<float>(sign);
    // Reference: the step 2..5 px inside (never beyond the middle of the segment).
    float ref = 0;
    int nref = 0;
    for (float d = 2.0f; d <= 5.0f; d += 1.0f) {
      if (d > 0.5f * len) break;
      ref += StepAt(L, t_end - s * d, nbx, nby, kH);
      ++nref;
    }
    if (nref == 0) {
      ref = StepAt(L, 0.5f * (t_end + t_other), nbx, nby, kH);
      nref = 1;
    }
    ref /= static_cast<float>(nref);
    if (ref <= 0) return t_end;
    const float half = 0.5f * ref;
    const float inside = std::min(kInside, 0.5f * len);
    float t = t_end - s * inside;
    float prev = StepAt(L, t, nbx, nby, kH);
    if (prev < half) return t_end;
    const int steps = static_cast<int>((inside + kOutside) / kStep + 0.5f);
    for (int i = 0; i < steps; ++i) {
      const float tn = t + s * kStep;
      const float px = static_cast<float>(L.cx) + tn * static_cast<float>(L.ux);
      const float py = static_cast<float>(L.cy) + tn * static_cast<float>(L.uy);
      if (!Inside(px, py, 1.0f)) return t;
      const float cur = StepAt(L, tn, nbx, nby, kH);
      if (cur < half) {
        // A single low sample inside a noisy edge is not its end: the next one must agree.
        const float tn2 = tn + s * kStep;
        const bool more = Inside(static_cast<float>(L.cx) + tn2 * static_cast<float>(L.ux),
                                 static_cast<float>(L.cy) + tn2 * static_cast<float>(L.uy), 1.0f);
        if (!more || StepAt(L, tn2, nbx, nby, kH) < half)
          return t + s * kStep * (prev - half) / (prev - cur);
        t = tn;
        prev = half;  // interpolate within the next step if it ends there
        continue;
      }
      t = tn;
      prev = cur;
    }
    return t_end;
  }

  /// Sub-pixel refinement of a chain piece; appends a candidate. `line` is the chain fit and
  /// [t0, t1] the extent of the piece along it.
  void AddPiece(const Line& chain_line, float t0, float t1) {
    if (num_cands >= max_cands) {
      overflow = true;
      return;
    }
    const int W = w, H = h;
    const std::uint16_t* M = mag.data();
    const double ux = chain_line.ux, uy = chain_line.uy;
    const double x0 = chain_line.cx + t0 * ux, y0 = chain_line.cy + t0 * uy;
    const double x1 = chain_line.cx + t1 * ux, y1 = chain_line.cy + t1 * uy;
    std::size_t np = 0;
    const int thr = edge_thr;
    // Pieces shorter than what is reported only matter when merged into longer ones; they keep
    // their chain line (lightly weighted) and skip the sub-pixel work.
    const bool refine = t1 - t0 >= opt.min_length_px - 1.0f;
    if (!refine) {
      // (np stays 0)
    } else if (std::fabs(ux) >= std::fabs(uy)) {
      // Near horizontal: one sample per column, the maximum searched along y.
      const double slope = uy / ux;
      const int xa = static_cast<int>(std::ceil(std::min(x0, x1)));
      const int xb = static_cast<int>(std::floor(std::max(x0, x1)));
      for (int x = std::max(xa, 1); x <= std::min(xb, W - 2); ++x) {
        const double yl = y0 + (x - x0) * slope;
        const int yi = RoundToInt(yl);
        if (yi < 2 || yi > H - 3) continue;
        int best = yi;
        int bm = M[yi * W + x];
        if (M[(yi - 1) * W + x] > bm) best = yi - 1, bm = M[(yi - 1) * W + x];
        if (M[(yi + 1) * W + x] > bm) best = yi + 1, bm = M[(yi + 1) * W + x];
        if (bm < thr || best < 2 || best > H - 3) continue;  // rows 0, H-1 hold no gradient
        const int a = M[(best - 1) * W + x], c = M[(best + 1) * W + x];
        if (a > bm || c > bm) continue;
        const int den = a - 2 * bm + c;
        const float off = den < 0 ? 0.5f * static_cast<float>(a - c) / static_cast<float>(den) : 0;
        points[np++] = {static_cast<float>(x), static_cast<float>(best) + off,
                        static_cast<float>(bm)};
      }
    } else {
      const double slope = ux / uy;
      const int ya = static_cast<int>(std::ceil(std::min(y0, y1)));
      const int yb = static_cast<int>(std::floor(std::max(y0, y1)));
      for (int y = std::max(ya, 1); y <= std::min(yb, H - 2); ++y) {
        const double xl = x0 + (y - y0) * slope;
        const int xi = RoundToInt(xl);
        if (xi < 2 || xi > W - 3) continue;
        const std::uint16_t* row = M + static_cast<std::size_t>(y) * W;
        int best = xi;
        int bm = row[xi];
        if (row[xi - 1] > bm) best = xi - 1, bm = row[xi - 1];
        if (row[xi + 1] > bm) best = xi + 1, bm = row[xi + 1];
        if (bm < thr || best < 2 || best > W - 3) continue;
        const int a = row[best - 1], c = row[best + 1];
        if (a > bm || c > bm) continue;
        const int den = a - 2 * bm + c;
        const float off = den < 0 ? 0.5f * static_cast<float>(a - c) / static_cast<float>(den) : 0;
        points[np++] = {static_cast<float>(best) + off, static_cast<float>(y),
                        static_cast<float>(bm)};
      }
    }
    Line L = chain_line;
    double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
    if (np >= 3) {
      // Weighted fit, then one pass without the points far from that fit.
      for (int pass = 0; pass < 2; ++pass) {
        double lim2 = 1e30;
        if (pass == 1) {
          double msr = 0;
          if (!FitFromMoments(sw, sx, sy, sxx, sxy, syy, &L, &msr)) break;
          const double lim = std::clamp(3.0 * std::sqrt(msr), 0.25, 1.0);
          lim2 = lim * lim;
        }
        double tw = 0, tx = 0, ty = 0, txx = 0, txy = 0, tyy = 0;
        for (std::size_t i = 0; i < np; ++i) {
          const double px = points[i].x, py = points[i].y, pw = points[i].w;
          if (pass == 1) {
            const double r = (px - L.cx) * -L.uy + (py - L.cy) * L.ux;
            if (r * r > lim2) continue;
          }
          tw += pw, tx += pw * px, ty += pw * py;
          txx += pw * px * px, txy += pw * px * py, tyy += pw * py * py;
        }
        if (pass == 1 && tw < 0.5 * sw) break;  // keep the first fit
        sw = tw, sx = tx, sy = ty, sxx = txx, sxy = txy, syy = tyy;
      }
      Line fitted;
      if (FitFromMoments(sw, sx, sy, sxx, sxy, syy, &fitted, nullptr)) {
        if (fitted.ux * ux + fitted.uy * uy < 0) fitted.ux = -fitted.ux, fitted.uy = -fitted.uy;
        L = fitted;
      }
    } else {
      // Short piece or too few sub-pixel points: keep the chain line, weight by length.
      const double wgt = std::max(1.0, static_cast<double>(t1 - t0)) * thr * (refine ? 1.0 : 0.25);
      const double mx = 0.5 * (x0 + x1), my = 0.5 * (y0 + y1);
      const double l2 = (t1 - t0) * (t1 - t0) / 12.0;
      sw = wgt, sx = wgt * mx, sy = wgt * my;
      sxx = wgt * (mx * mx + l2 * ux * ux);
      sxy = wgt * (mx * my + l2 * ux * uy);
      syy = wgt * (my * my + l2 * uy * uy);
    }
    // Extent along the refined line.
    float ta = static_cast<float>((x0 - L.cx) * L.ux + (y0 - L.cy) * L.uy);
    float tb = static_cast<float>((x1 - L.cx) * L.ux + (y1 - L.cy) * L.uy);
    if (tb < ta) std::swap(ta, tb);
    // Polarity from the smoothed frame on both sides (nearest pixels 1.5 px away).
    const float nlx = static_cast<float>(L.uy), nly = static_cast<float>(-L.ux);  // left normal
    int step_sum = 0;
    const int ns = std::clamp(static_cast<int>(tb - ta) / 2, 2, 8);
    for (int i = 0; i < ns; ++i) {
      const float t = ta + (tb - ta) * (static_cast<float>(i) + 0.5f) / static_cast<float>(ns);
      const float px = static_cast<float>(L.cx) + t * static_cast<float>(L.ux);
      const float py = static_cast<float>(L.cy) + t * static_cast<float>(L.uy);
      step_sum += SmoothNearest(px + 1.5f * nlx, py + 1.5f * nly) -
                  SmoothNearest(px - 1.5f * nlx, py - 1.5f * nly);
    }
    Candidate& c = cands[num_cands++];
    c.sw = sw, c.sx = sx, c.sy = sy, c.sxx = sxx, c.sxy = sxy, c.syy = syy;
    c.ux = static_cast<float>(L.ux), c.uy = static_cast<float>(L.uy);
    c.x1 = static_cast<float>(L.cx) + ta * c.ux, c.y1 = static_cast<float>(L.cy) + ta * c.uy;
    c.x2 = static_cast<float>(L.cx) + tb * c.ux, c.y2 = static_cast<float>(L.cy) + tb * c.uy;
    c.contrast = 0;
    c.polarity = step_sum >= 0 ? 1 : -1;
    c.angle = AngleOf(c.ux, c.uy);
    c.alive = true;
  }

  int SmoothNearest(float x, float y) const {
    const int xi = std::clamp(static_cast<int>(x + 0.5f), 0, w - 1);
    const int yi = std::clamp(static_cast<int>(y + 0.5f), 0, h - 1);
    return smooth[static_cast<std::size_t>(yi) * w + xi];
  }

  /// End points where the edge ends, and the contrast, of a candidate that is to be reported.
  /// Returns false when nothing is left of it.
  bool Finalize(Candidate& c) const {
    Line L;
    L.cx = c.x1, L.cy = c.y1, L.ux = c.ux, L.uy = c.uy;
    const float tb = (c.x2 - c.x1) * c.ux + (c.y2 - c.y1) * c.uy;
    const float nlx = c.uy, nly = -c.ux;
    const float nbx = nlx * c.polarity, nby = nly * c.polarity;
    float ea = RefineEnd(L, 0.0f, tb, -1, nbx, nby);
    float eb = RefineEnd(L, tb, 0.0f, +1, nbx, nby);
    // Keep the segment on the image (pixel centres 0 .. w-1, 0 .. h-1).
    auto clip = [&](float p0, float d, float lo, float hi) {
      if (d == 0.0f) return p0 >= lo && p0 <= hi;
      float t0 = (lo - p0) / d, t1 = (hi - p0) / d;
      if (t0 > t1) std::swap(t0, t1);
      ea = std::max(ea, t0), eb = std::min(eb, t1);
      return true;
    };
    if (!clip(c.x1, c.ux, 0.0f, static_cast<float>(w - 1)) ||
        !clip(c.y1, c.uy, 0.0f, static_cast<float>(h - 1)))
      return false;
    if (!(eb > ea)) return false;
    float far_sum = 0;
    const int ns = std::clamp(static_cast<int>(eb - ea) / 3, 3, 12);
    for (int i = 0; i < ns; ++i) {
      const float t = ea + (eb - ea) * (static_cast<float>(i) + 0.5f) / static_cast<float>(ns);
      far_sum += StepAt(L, t, nbx, nby, 2.5f);
    }
    c.contrast = std::max(0.0f, far_sum) / (16.0f * static_cast<float>(ns));
    const float x0 = c.x1, y0 = c.y1;
    c.x1 = x0 + ea * c.ux, c.y1 = y0 + ea * c.uy;
    c.x2 = x0 + eb * c.ux, c.y2 = y0 + eb * c.uy;
    return true;
  }

  /// Cuts the chain into straight pieces and refines each.
  void FitChain(std::size_t n, std::size_t min_pix) {
    const float tol = opt.line_fit_tolerance_px;
    const std::uint32_t* C = chain.data();
    auto px = [&](std::size_t i) { return static_cast<int>(C[i] & 0xFFFFu); };
    auto py = [&](std::size_t i) { return static_cast<int>(C[i] >> 16); };
    // Integer moments of pixel coordinates relative to the piece's first pixel (exact).
    struct Sums {
      std::int64_t n = 0, x = 0, y = 0, xx = 0, xy = 0, yy = 0;
      void Add(std::int64_t u, std::int64_t v) {
        n += 1, x += u, y += v, xx += u * u, xy += u * v, yy += v * v;
      }
      [[nodiscard]] Line Fit() const {
        Line L;
        FitFromMoments(static_cast<double>(n), static_cast<double>(x), static_cast<double>(y),
                       static_cast<double>(xx), static_cast<double>(xy), static_cast<double>(yy),
                       &L, nullptr);
        return L;
      }
    };
    // Distance of (u, v) from a line, in float (the per-pixel test).
    struct Near {
      float cx, cy, nx, ny;
      explicit Near(const Line& L)
          : cx(static_cast<float>(L.cx)),
            cy(static_cast<float>(L.cy)),
            nx(static_cast<float>(-L.uy)),
            ny(static_cast<float>(L.ux)) {}
      [[nodiscard]] float Dist(int u, int v) const {
        return std::fabs((static_cast<float>(u) - cx) * nx + (static_cast<float>(v) - cy) * ny);
      }
    };
    std::size_t i = 0;
    while (n - i >= min_pix) {
      // Initial fit on min_pix pixels, relative to the first one.
      const int ox = px(i), oy = py(i);
      Sums sum;
      for (std::size_t j = i; j < i + min_pix; ++j)
        sum.Add(px(j) - ox, py(j) - oy);
      Line L = sum.Fit();
      Near near(L);
      bool ok = true;
      for (std::size_t j = i; j < i + min_pix && ok; ++j)
        ok = near.Dist(px(j) - ox, py(j) - oy) <= tol;
      if (!ok) {
        ++i;
        continue;
      }
      std::size_t j = i + min_pix;
      std::size_t since_fit = 0;
      while (j < n) {
        const int x = px(j) - ox, y = py(j) - oy;
        if (near.Dist(x, y) > tol) {
          // The line of a short piece is uncertain (digitization): refit with this pixel, and
          // keep it when both it and the first pixel of the piece are within tolerance of that.
          Sums with = sum;
          with.Add(x, y);
          const Line T = with.Fit();
          const Near t(T);
          if (t.Dist(x, y) > tol || t.Dist(0, 0) > tol) break;
          L = T;
          near = t;
          since_fit = 0;
        }
        sum.Add(x, y);
        ++j;
        // Refit at geometrically spaced lengths (the line settles as the piece grows).
        if (++since_fit >= std::max<std::size_t>(4, (j - i) / 4)) {
          L = sum.Fit();
          near = Near(L);
          since_fit = 0;
        }
      }
      L = sum.Fit();
      // Orient from the first to the last pixel of the piece.
      const double ex = px(j - 1) - ox, ey = py(j - 1) - oy;
      if ((ex * L.ux + ey * L.uy) < 0) L.ux = -L.ux, L.uy = -L.uy;
      const double t0 = (0 - L.cx) * L.ux + (0 - L.cy) * L.uy;
      const double t1 = (ex - L.cx) * L.ux + (ey - L.cy) * L.uy;
      L.cx += ox, L.cy += oy;
      AddPiece(L, static_cast<float>(t0), static_cast<float>(t1));
      if (overflow) return;
      i = j;
    }
  }

  // ---- stage 6 -------------------------------------------------------------------------------
  /// Merges `b` into `a` when they are pieces of one straight edge. The short piece's direction
  /// is uncertain, so the geometry is judged by where the shorter piece's end points lie
  /// relative to the longer piece's line, and by the joint fit.
  bool TryMerge(Candidate& a, const Candidate& b) const {
    const float len_a = Length(a.x2 - a.x1, a.y2 - a.y1);
    const float len_b = Length(b.x2 - b.x1, b.y2 - b.y1);
    const Candidate& lg = len_a >= len_b ? a : b;
    const Candidate& sh = len_a >= len_b ? b : a;
    const float len_s = std::min(len_a, len_b), len_l = std::max(len_a, len_b);
    const float tol = opt.merge_max_offset_px;
    // Bright-side normals must agree to within the angle tolerance, widened by what the short
    // piece's direction can be off by.
    const float nlx = lg.uy * lg.polarity, nly = -lg.ux * lg.polarity;
    const float nsx = sh.uy * sh.polarity, nsy = -sh.ux * sh.polarity;
    const float cosang = nlx * nsx + nly * nsy;
    if (cosang < merge_cos) {
      const float sin_extra = std::min(1.0f, 2.0f * tol / std::max(len_s, 1.0f));
      // cos(a + e) = cos a cos e - sin a sin e
      const float cos_extra = std::sqrt(1.0f - sin_extra * sin_extra);
      const float sin_tol = std::sqrt(std::max(0.0f, 1.0f - merge_cos * merge_cos));
      if (cosang < merge_cos * cos_extra - sin_tol * sin_extra) return false;
    }
    // Gap along the longer piece.
    float t1 = (sh.x1 - lg.x1) * lg.ux + (sh.y1 - lg.y1) * lg.uy;
    float t2 = (sh.x2 - lg.x1) * lg.ux + (sh.y2 - lg.y1) * lg.uy;
    if (t2 < t1) std::swap(t1, t2);
    const float gap = std::max(t1 - len_l, -t2);
    const bool bridge = gap > opt.merge_max_gap_px;
    if (bridge && gap > opt.merge_max_bridge_px) return false;
    auto dist = [](const Candidate& c, float x, float y) {
      return std::fabs((x - c.x1) * -c.uy + (y - c.y1) * c.ux);
    };
    if (dist(lg, sh.x1, sh.y1) > tol || dist(lg, sh.x2, sh.y2) > tol) return false;
    // Joint fit: small residual, and every end point close to the joint line.
    const double sw = a.sw + b.sw, sx = a.sx + b.sx, sy = a.sy + b.sy;
    const double sxx = a.sxx + b.sxx, sxy = a.sxy + b.sxy, syy = a.syy + b.syy;
    Line L;
    double msr = 0;
    if (!FitFromMoments(sw, sx, sy, sxx, sxy, syy, &L, &msr)) return false;
    const double rms_tol = 0.5 * std::max(0.5f, tol);
    if (msr > rms_tol * rms_tol) return false;
    if (L.ux * a.ux + L.uy * a.uy < 0) L.ux = -L.ux, L.uy = -L.uy;
    const float xs[4] = {a.x1, a.x2, b.x1, b.x2}, ys[4] = {a.y1, a.y2, b.y1, b.y2};
    float tmin = 1e30f, tmax = -1e30f;
    for (int i = 0; i < 4; ++i) {
      const float dx = static_cast<float>(xs[i] - L.cx), dy = static_cast<float>(ys[i] - L.cy);
      if (std::fabs(dx * static_cast<float>(-L.uy) + dy * static_cast<float>(L.ux)) > tol)
        return false;
      const float t = dx * static_cast<float>(L.ux) + dy * static_cast<float>(L.uy);
      tmin = std::min(tmin, t), tmax = std::max(tmax, t);
    }
    const float nax = a.uy * a.polarity, nay = -a.ux * a.polarity;
    if (bridge && !GapIsBridged(L, a, b, nax, nay)) return false;
    a.contrast = (a.contrast * len_a + b.contrast * len_b) / std::max(len_a + len_b, 1e-3f);
    a.sw = sw, a.sx = sx, a.sy = sy, a.sxx = sxx, a.sxy = sxy, a.syy = syy;
    const float ux = static_cast<float>(L.ux), uy = static_cast<float>(L.uy);
    a.polarity = (nax * uy - nay * ux) >= 0 ? 1 : -1;
    a.ux = ux, a.uy = uy;
    a.x1 = static_cast<float>(L.cx) + tmin * ux, a.y1 = static_cast<float>(L.cy) + tmin * uy;
    a.x2 = static_cast<float>(L.cx) + tmax * ux, a.y2 = static_cast<float>(L.cy) + tmax * uy;
    a.angle = AngleOf(ux, uy);
    a.len = tmax - tmin;
    return true;
  }

  /// True when the step across the joint line `L` persists through the gap between a and b:
  /// at least 80% of the gap samples (1 px apart) reach half of the step measured just inside
  /// the two pieces. (nbx, nby): the bright-side normal.
  bool GapIsBridged(const Line& L, const Candidate& a, const Candidate& b, float nbx,
                    float nby) const {
    auto along = [&](float x, float y) {
      return static_cast<float>((x - L.cx) * L.ux + (y - L.cy) * L.uy);
    };
    float a0 = along(a.x1, a.y1), a1 = along(a.x2, a.y2);
    float b0 = along(b.x1, b.y1), b1 = along(b.x2, b.y2);
    if (a1 < a0) std::swap(a0, a1);
    if (b1 < b0) std::swap(b0, b1);
    if (b0 < a0) std::swap(a0, b0), std::swap(a1, b1);  // a first along L
    const float g0 = a1, g1 = b0;                       // the gap
    if (!(g1 > g0)) return true;
    constexpr float kH = 1.0f;
    float ref = 0;
    for (float d : {2.0f, 4.0f}) {
      ref += StepAt(L, std::max(a0, g0 - d), nbx, nby, kH);
      ref += StepAt(L, std::min(b1, g1 + d), nbx, nby, kH);
    }
    ref *= 0.25f;
    if (ref <= 0) return false;
    int n = 0, good = 0;
    for (float t = g0 + 0.5f; t < g1; t += 1.0f, ++n)
      good += StepAt(L, t, nbx, nby, kH) >= 0.5f * ref;
    return n == 0 || good * 5 >= n * 4;
  }

  /// Representative of a candidate after merges (path halving).
  std::uint32_t Find(std::uint32_t i) {
    while (parent[i] != i) {
      parent[i] = parent[parent[i]];
      i = parent[i];
    }
    return i;
  }

  /// Fills `g` (cells of size `cell`) with the end points of the alive candidates whose length
  /// is at least `min_len`.
  void BuildGrid(EndGrid& g, float cell, float min_len) {
    const std::size_t n = num_cands;
    g.inv = 1.0f / cell;
    g.gw = std::min(g.max_w, static_cast<int>(static_cast<float>(w) * g.inv) + 1);
    g.gh = std::min(g.max_h, static_cast<int>(static_cast<float>(h) * g.inv) + 1);
    const std::size_t ncell = static_cast<std::size_t>(g.gw) * g.gh;
    std::fill(g.start.begin(), g.start.begin() + static_cast<std::ptrdiff_t>(ncell) + 1, 0u);
    for (std::size_t i = 0; i < n; ++i) {
      const Candidate& c = cands[i];
      if (c.len < min_len) continue;
      ++g.start[g.CellOf(c.x1, c.y1) + 1];
      ++g.start[g.CellOf(c.x2, c.y2) + 1];
    }
    for (std::size_t k = 0; k < ncell; ++k)
      g.start[k + 1] += g.start[k];
    std::copy(g.start.begin(), g.start.begin() + static_cast<std::ptrdiff_t>(ncell),
              g.fill.begin());
    for (std::size_t i = 0; i < n; ++i) {
      const Candidate& c = cands[i];
      if (c.len < min_len) continue;
      const float nx = c.uy * static_cast<float>(c.polarity);
      const float ny = -c.ux * static_cast<float>(c.polarity);
      g.entries[g.fill[g.CellOf(c.x1, c.y1)]++] = {c.x1, c.y1,  nx,
                                                   ny,   c.len, static_cast<std::uint32_t>(i)};
      g.entries[g.fill[g.CellOf(c.x2, c.y2)]++] = {c.x2, c.y2,  nx,
                                                   ny,   c.len, static_cast<std::uint32_t>(i)};
    }
  }

  /// Tries to merge candidate i with the candidates that have an end point within `reach` of
  /// one of its ends in grid `g` (cells of size >= reach). Returns true after one merge.
  bool MergeFrom(const EndGrid& g, std::size_t i, float reach, float cos_filter, float sin_dir) {
    const Candidate& a = cands[i];
    const float nx = a.uy * static_cast<float>(a.polarity);
    const float ny = -a.ux * static_cast<float>(a.polarity);
    const float reach2 = reach * reach;
    const float tol2 = opt.merge_max_offset_px * opt.merge_max_offset_px;
    for (int e = 0; e < 2; ++e) {
      const float x = e ? a.x2 : a.x1, y = e ? a.y2 : a.y1;
      int x0, y0, x1, y1;
      g.Block(x, y, &x0, &y0, &x1, &y1);
      for (int gy = y0; gy <= y1; ++gy) {
        for (int gx = x0; gx <= x1; ++gx) {
          const std::size_t cidx = static_cast<std::size_t>(gy) * g.gw + gx;
          for (std::uint32_t k = g.start[cidx]; k < g.start[cidx + 1]; ++k) {
            const EndGrid::Entry& en = g.entries[k];
            const float dx = en.x - x, dy = en.y - y;
            const float d2 = dx * dx + dy * dy;
            if (d2 > reach2 || en.nx * nx + en.ny * ny < cos_filter) continue;
            // Near a's line: within the offset tolerance plus what the direction uncertainty
            // allows over the distance (squared, loosely).
            const float lateral = dx * nx + dy * ny;
            if (lateral * lateral > 2.0f * (tol2 + d2 * sin_dir * sin_dir)) continue;
            const std::uint32_t j = Find(en.cand);
            if (j == i || !cands[j].alive) continue;
            // The earlier (stronger) candidate survives, so the output order is kept.
            const std::uint32_t keep = std::min<std::uint32_t>(static_cast<std::uint32_t>(i), j);
            const std::uint32_t drop = std::max<std::uint32_t>(static_cast<std::uint32_t>(i), j);
            if (!TryMerge(cands[keep], cands[drop])) continue;
            cands[drop].alive = false;
            parent[drop] = keep;
            return true;
          }
        }
      }
    }
    return false;
  }

  /// Merges broken pieces. Every candidate is tried against those with an end point within the
  /// gap reach of one of its own ends; candidates of at least min_length_px also against all
  /// within the bridge reach (TryMerge then asks for edge evidence in the gap). End points are
  /// found in two grids (cells of the gap reach and of the bridge reach), 2x2 cells per query.
  void MergePass() {
    const std::size_t n = num_cands;
    if (n < 2 || (opt.merge_max_gap_px <= 0 && opt.merge_max_bridge_px <= 0)) return;
    const float reach = opt.merge_max_gap_px + opt.merge_max_offset_px;
    const float reach_far =
        std::max(opt.merge_max_gap_px, opt.merge_max_bridge_px) + opt.merge_max_offset_px;
    const float long_len = opt.min_length_px;
    for (std::size_t i = 0; i < n; ++i) {
      parent[i] = static_cast<std::uint32_t>(i);
      cands[i].len = Length(cands[i].x2 - cands[i].x1, cands[i].y2 - cands[i].y1);
    }
    BuildGrid(near_grid, std::max(4.0f, reach), 0.0f);
    const bool bridging = reach_far > reach;
    if (bridging) BuildGrid(far_grid, std::max(4.0f, reach_far), 0.0f);
    // Loosest direction agreement TryMerge can accept (the shortest pieces have min_piece_len
    // pixels): a cheap filter before calling it.
    const float max_ang =
        opt.merge_max_angle_deg * std::numbers::pi_v<float> / 180.0f +
        std::asin(std::min(1.0f, 2.0f * opt.merge_max_offset_px / std::max(1.0f, min_piece_len)));
    const float cos_filter = max_ang >= std::numbers::pi_v<float> ? -1.0f : std::cos(max_ang);
    const float sin_filter = std::sin(std::min(max_ang, 0.5f * std::numbers::pi_v<float>));
    for (std::size_t i = 0; i < n; ++i) {
      while (cands[i].alive) {
        if (MergeFrom(near_grid, i, reach, cos_filter, sin_filter)) continue;
        if (bridging && cands[i].len >= long_len &&
            MergeFrom(far_grid, i, reach_far, cos_filter, sin_filter))
          continue;
        break;
      }
    }
  }

  // ---- stage 7 -------------------------------------------------------------------------------
  /// log10 P[Binomial(n, p) >= k].
  double Log10Tail(int n, int k, double p) const {
    n = std::min(n, static_cast<int>(log10_fact.size()) - 1);
    k = std::min(k, n);
    if (k <= 0) return 0.0;
    if (k > n) return -1e30;
    if (static_cast<double>(k) <= n * p) return 0.0;  // not significant at all
    const double q = 1.0 - p;
    const double log_term = log10_fact[n] - log10_fact[k] - log10_fact[n - k] + k * std::log10(p) +
                            (n - k) * std::log10(q);
    double sum = 1.0, term = 1.0;
    const double r = p / q;
    for (int i = k + 1; i <= n; ++i) {
      term *= static_cast<double>(n - i + 1) / static_cast<double>(i) * r;
      sum += term;
      if (term < sum * 1e-10) break;
    }
    return log_term + std::log10(sum);
  }

  bool Validate(const Candidate& c, double log10_tests) const {
    const float dx = c.x2 - c.x1, dy = c.y2 - c.y1;
    const float len = Length(dx, dy);
    if (len < 1.0f) return false;
    const float ux = dx / len, uy = dy / len;
    const float nbx = uy * c.polarity, nby = -ux * c.polarity;
    const int n = static_cast<int>(len) + 1;
    const int W = w;
    const std::uint16_t* S = smooth.data();
    constexpr float kTan8 = 0.41421356f, kTan16 = 0.19891237f, kTan32 = 0.09849140f;
    int k8 = 0, k16 = 0, k32 = 0, nvalid = 0;
    const float step = n > 1 ? len / static_cast<float>(n - 1) : 0.0f;
    // Rounded positions as truncations of x + 0.5 (anything left of 0.5 is out anyway).
    float x = c.x1 + 0.5f, y = c.y1 + 0.5f;
    const float sx = ux * step, sy = uy * step;
    for (int i = 0; i < n; ++i, x += sx, y += sy) {
      const int xi = static_cast<int>(x), yi = static_cast<int>(y);
      ++nvalid;
      if (x < 1.0f || y < 1.0f || xi > W - 2 || yi > h - 2) continue;
      const std::uint16_t* s1 = S + static_cast<std::size_t>(yi) * W + xi;
      const std::uint16_t* s0 = s1 - W;
      const std::uint16_t* s2 = s1 + W;
      const int gx = (s0[1] - s0[-1]) + 2 * (s1[1] - s1[-1]) + (s2[1] - s2[-1]);
      const int gy = (s2[-1] + 2 * s2[0] + s2[1]) - (s0[-1] + 2 * s0[0] + s0[1]);
      const float along_n = static_cast<float>(gx) * nbx + static_cast<float>(gy) * nby;
      if (along_n <= 0) continue;
      const float along_u = std::fabs(static_cast<float>(gx) * ux + static_cast<float>(gy) * uy);
      if (along_u <= kTan8 * along_n) {
        ++k8;
        if (along_u <= kTan16 * along_n) {
          ++k16;
          if (along_u <= kTan32 * along_n) ++k32;
        }
      }
    }
    const double best = std::min({Log10Tail(nvalid, k8, 1.0 / 8), Log10Tail(nvalid, k16, 1.0 / 16),
                                  Log10Tail(nvalid, k32, 1.0 / 32)});
    return log10_tests + best <= opt.max_log10_nfa;
  }
};

SegmentDetector::SegmentDetector(const SegmentDetectorOptions& options)
    : state_(std::make_unique<State>(options)) {}
SegmentDetector::~SegmentDetector() = default;
SegmentDetector::SegmentDetector(SegmentDetector&&) noexcept = default;
SegmentDetector& SegmentDetector::operator=(SegmentDetector&&) noexcept = default;

const SegmentDetectorOptions& SegmentDetector::options() const {
  return state_->opt;
}

SmoothedFrame SegmentDetector::smoothed() const {
  const State& st = *state_;
  if (!st.smoothed_valid) return {};
  return {st.smooth.data(), st.w, st.h,
          static_cast<float>(st.edge_thr) / static_cast<float>(kUnitsPerGrey[st.smoothing])};
}

DetectStatus SegmentDetector::Detect(const ImageView& image, FixedVector<Segment>& out) {
  out.clear();
  state_->smoothed_valid = false;
  if (image.empty()) return DetectStatus::kEmptyImage;
  State& st = *state_;
  const SegmentDetectorOptions& o = st.opt;
  if (image.width > o.max_width || image.height > o.max_height) return DetectStatus::kImageTooLarge;
  if (image.width < 8 || image.height < 8) return DetectStatus::kOk;  // nothing fits
  st.w = image.width;
  st.h = image.height;
  st.overflow = false;
  st.num_cands = 0;

  // 1. Smoothing, gradient, noise level, thresholds.
  st.smoothing = o.smoothing;
  if (st.smoothing < 0) st.smoothing = st.RawNoiseMedian(image) >= kAutoSmoothRawMedian ? 2 : 0;
  st.GradientPass(image);
  st.smoothed_valid = true;
  const float units = static_cast<float>(kUnitsPerGrey[st.smoothing]);
  const float noise = o.noise_factor * static_cast<float>(st.MedianMagnitude());
  st.edge_thr = std::max(1, static_cast<int>(std::max(units * o.min_gradient, noise) + 0.5f));
  st.anchor_thr = static_cast<int>(o.anchor_factor * static_cast<float>(st.edge_thr) + 0.5f);
  st.anchor_margin = static_cast<int>(units * o.anchor_margin + 0.5f);

  // 2. Anchors (raster order).
  const std::size_t na = st.FindAnchors();

  // 3-5. Chains, straight pieces, sub-pixel candidates.
  const std::size_t min_pix =
      static_cast<std::size_t>(std::max(5.0f, std::ceil(0.8f * o.min_length_px)));
  st.min_piece_len = static_cast<float>(min_pix);
  std::uint8_t* F = st.flags.data();
  const std::uint32_t W = static_cast<std::uint32_t>(st.w);
  for (std::size_t ai = 0; ai < na && !st.overflow; ++ai) {
    const std::uint32_t a = st.anchors[ai];
    if (F[a] & kEdge) continue;
    F[a] |= kEdge;
    std::size_t la, lb;
    if (F[a] & kHorizontal) {
      la = st.Walk(a, -1, 0, st.walk_a.data());
      lb = st.Walk(a, 1, 0, st.walk_b.data());
    } else {
      la = st.Walk(a, 0, -1, st.walk_a.data());
      lb = st.Walk(a, 0, 1, st.walk_b.data());
    }
    const std::size_t n = la + 1 + lb;
    if (n < min_pix) continue;
    std::uint32_t* C = st.chain.data();
    for (std::size_t i = 0; i < la; ++i)
      C[i] = st.walk_a[la - 1 - i];
    C[la] = (a % W) | ((a / W) << 16);
    std::memcpy(C + la + 1, st.walk_b.data(), lb * sizeof(std::uint32_t));
    st.FitChain(n, min_pix);
  }

  // 6. Merge broken pieces.
  st.MergePass();

  // 7. Validate, place the end points, report.
  const double log10_tests =
      2.0 * std::log10(static_cast<double>(st.w) * static_cast<double>(st.h)) + std::log10(3.0);
  bool full = st.overflow;
  for (std::size_t i = 0; i < st.num_cands; ++i) {
    Candidate& c = st.cands[i];
    if (!c.alive) continue;
    if (Length(c.x2 - c.x1, c.y2 - c.y1) < o.min_length_px) continue;
    if (!st.Validate(c, log10_tests)) continue;
    if (!st.Finalize(c)) continue;
    if (c.contrast < o.min_contrast || Length(c.x2 - c.x1, c.y2 - c.y1) < o.min_length_px) continue;
    Segment s;
    // Canonical orientation: left to right (top to bottom when vertical).
    const bool flip = c.x2 < c.x1 || (c.x2 == c.x1 && c.y2 < c.y1);
    if (flip) {
      s.x1 = c.x2, s.y1 = c.y2, s.x2 = c.x1, s.y2 = c.y1;
      s.polarity = static_cast<std::int8_t>(-c.polarity);
    } else {
      s.x1 = c.x1, s.y1 = c.y1, s.x2 = c.x2, s.y2 = c.y2;
      s.polarity = c.polarity;
    }
    s.contrast = c.contrast;
    if (!out.push_back(s)) {
      full = true;
      break;
    }
  }
  return full ? DetectStatus::kTooManySegments : DetectStatus::kOk;
}

}  // namespace tribors
