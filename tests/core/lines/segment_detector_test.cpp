// SegmentDetector on synthetic images with known edges: polygons rendered with area-sampled
// anti-aliasing (16 x 16 supersampling of every pixel the boundary crosses), at sub-pixel
// positions and arbitrary angles.
#include "core/lines/segment_detector.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>
#include <vector>

namespace tribors {
namespace {

constexpr float kMaxEndpointErrorPx = 0.3f;  ///< clean edges: end point vs true corner
constexpr float kMaxLineErrorPx = 0.3f;      ///< clean edges: distance of the ends to the true line
constexpr float kMaxNoisyLineErrorPx = 0.5f;  ///< low contrast in noise
constexpr float kMatchAngleDeg = 3.0f;        ///< a detection belongs to a true edge within this
constexpr float kMatchDistPx = 1.5f;          ///< ... and this distance
constexpr int kMaxNoiseSegments = 2;          ///< pure noise may give at most this many

struct Pt {
  double x, y;
};

/// A convex polygon of one grey value, drawn over what is below.
struct Shape {
  std::vector<Pt> corners;  // convex, either orientation
  double value;
};

struct TestImage {
  int width = 0, height = 0;
  std::ptrdiff_t stride = 0;
  std::vector<std::uint8_t> pixels;
  [[nodiscard]] ImageView view() const { return {pixels.data(), width, height, stride}; }
};

bool Inside(const std::vector<Pt>& poly, double x, double y) {
  int sign = 0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Pt a = poly[i], b = poly[(i + 1) % poly.size()];
    const double c = (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x);
    const int s = c > 0 ? 1 : -1;
    if (sign == 0) sign = s;
    if (s != sign) return false;
  }
  return true;
}

double SceneValue(const std::vector<Shape>& shapes, double background, double x, double y) {
  double v = background;
  for (const Shape& s : shapes)
    if (Inside(s.corners, x, y)) v = s.value;
  return v;
}

/// Renders the scene (pixel (x, y) covers [x-0.5, x+0.5] x [y-0.5, y+0.5]), adds Gaussian noise,
/// rounds to 8 bits. Padding bytes beyond the width hold garbage the detector must ignore.
TestImage Render(int width, int height, const std::vector<Shape>& shapes, double background,
                 double noise_sigma = 0.0, unsigned seed = 1, int padding = 0) {
  TestImage img;
  img.width = width;
  img.height = height;
  img.stride = width + padding;
  img.pixels.assign(static_cast<std::size_t>(img.stride) * height, 0);
  std::mt19937 rng(seed), garbage_rng(seed + 1000);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_int_distribution<int> garbage(0, 255);
  constexpr int kSuper = 16;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const double c[4] = {SceneValue(shapes, background, x - 0.5, y - 0.5),
                           SceneValue(shapes, background, x + 0.5, y - 0.5),
                           SceneValue(shapes, background, x - 0.5, y + 0.5),
                           SceneValue(shapes, background, x + 0.5, y + 0.5)};
      double v = c[0];
      if (c[1] != c[0] || c[2] != c[0] || c[3] != c[0] ||
          SceneValue(shapes, background, x, y) != c[0]) {
        double sum = 0;
        for (int i = 0; i < kSuper; ++i)
          for (int j = 0; j < kSuper; ++j)
            sum += SceneValue(shapes, background, x - 0.5 + (j + 0.5) / kSuper,
                              y - 0.5 + (i + 0.5) / kSuper);
        v = sum / (kSuper * kSuper);
      }
      if (noise_sigma > 0) v += noise_sigma * noise(rng);
      img.pixels[static_cast<std::size_t>(y) * img.stride + x] =
          static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
    for (int x = width; x < img.stride; ++x)
      img.pixels[static_cast<std::size_t>(y) * img.stride + x] =
          static_cast<std::uint8_t>(garbage(garbage_rng));
  }
  return img;
}

std::vector<Pt> Rectangle(double cx, double cy, double w, double h, double angle_rad) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  std::vector<Pt> p;
  for (const auto& [u, v] : {std::pair{-0.5, -0.5}, {0.5, -0.5}, {0.5, 0.5}, {-0.5, 0.5}})
    p.push_back({cx + c * u * w - s * v * h, cy + s * u * w + c * v * h});
  return p;
}

struct Match {
  const Segment* segment = nullptr;
  double line_error = 0;      ///< [px] largest distance of its end points to the true line
  double endpoint_error = 0;  ///< [px] largest distance of an end to the nearest true corner
  double coverage = 0;        ///< share of the true edge covered by its projection
};

/// The longest detection along the true edge a -> b.
Match FindEdge(const FixedVector<Segment>& segs, Pt a, Pt b) {
  const double len = std::hypot(b.x - a.x, b.y - a.y);
  const double ux = (b.x - a.x) / len, uy = (b.y - a.y) / len;
  Match best;
  double best_len = 0;
  for (const Segment& s : segs) {
    const double l = s.length();
    if (l <= 0) continue;
    const double cosang = std::fabs((s.dx() * ux + s.dy() * uy) / l);
    if (cosang < std::cos(kMatchAngleDeg * std::numbers::pi / 180.0)) continue;
    const double d1 = std::fabs((s.x1 - a.x) * -uy + (s.y1 - a.y) * ux);
    const double d2 = std::fabs((s.x2 - a.x) * -uy + (s.y2 - a.y) * ux);
    if (d1 > kMatchDistPx || d2 > kMatchDistPx) continue;
    const double t1 = (s.x1 - a.x) * ux + (s.y1 - a.y) * uy;
    const double t2 = (s.x2 - a.x) * ux + (s.y2 - a.y) * uy;
    if (std::max(t1, t2) < 0 || std::min(t1, t2) > len) continue;
    if (l <= best_len) continue;
    best_len = l;
    best.segment = &s;
    best.line_error = std::max(d1, d2);
    auto corner_err = [&](double x, double y) {
      return std::min(std::hypot(x - a.x, y - a.y), std::hypot(x - b.x, y - b.y));
    };
    best.endpoint_error = std::max(corner_err(s.x1, s.y1), corner_err(s.x2, s.y2));
    best.coverage = (std::min(std::max(t1, t2), len) - std::max(std::min(t1, t2), 0.0)) / len;
  }
  return best;
}

/// +1 when `inside` (a point of the brighter region) is on the left of s, i.e. on the side of
/// the normal (dy, -dx).
int ExpectedPolarity(const Segment& s, Pt inside) {
  const double side = (inside.x - s.x1) * s.dy() + (inside.y - s.y1) * -s.dx();
  return side > 0 ? 1 : -1;
}

SegmentDetectorOptions Options(int w, int h) {
  SegmentDetectorOptions o;
  o.max_width = w;
  o.max_height = h;
  return o;
}

/// The segments of `img` with Options() and the given smoothing (the detector must report kOk).
FixedVector<Segment> DetectWithSmoothing(const TestImage& img, int smoothing) {
  SegmentDetectorOptions o = Options(img.width, img.height);
  o.smoothing = smoothing;
  SegmentDetector detector(o);
  FixedVector<Segment> segs(o.max_segments);
  EXPECT_EQ(detector.Detect(img.view(), segs), DetectStatus::kOk) << "smoothing " << smoothing;
  return segs;
}

TEST(SegmentDetector, CleanRectanglesAreSubPixelAccurate) {
  constexpr int kW = 320, kH = 240;
  SegmentDetector detector(Options(kW, kH));
  FixedVector<Segment> segs(detector.options().max_segments);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst_line = 0, worst_end = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const double angle = u(rng) * std::numbers::pi;
    const auto rect =
        Rectangle(140 + 40 * u(rng), 100 + 40 * u(rng), 70 + 50 * u(rng), 50 + 40 * u(rng), angle);
    const bool bright_inside = trial % 2 == 0;
    const TestImage img =
        Render(kW, kH, {{rect, bright_inside ? 170.0 : 60.0}}, bright_inside ? 90.0 : 140.0);
    ASSERT_EQ(detector.Detect(img.view(), segs), DetectStatus::kOk);
    const Pt centre{(rect[0].x + rect[2].x) / 2, (rect[0].y + rect[2].y) / 2};
    for (int e = 0; e < 4; ++e) {
      const Match m = FindEdge(segs, rect[e], rect[(e + 1) % 4]);
      ASSERT_NE(m.segment, nullptr) << "trial " << trial << " edge " << e;
      EXPECT_LE(m.line_error, kMaxLineErrorPx) << "trial " << trial << " edge " << e;
      EXPECT_LE(m.endpoint_error, kMaxEndpointErrorPx) << "trial " << trial << " edge " << e;
      const int expected = ExpectedPolarity(*m.segment, centre) * (bright_inside ? 1 : -1);
      EXPECT_EQ(m.segment->polarity, expected) << "trial " << trial << " edge " << e;
      EXPECT_NEAR(m.segment->contrast, 80.0, 8.0) << "trial " << trial << " edge " << e;
      worst_line = std::max(worst_line, m.line_error);
      worst_end = std::max(worst_end, m.endpoint_error);
    }
  }
  RecordProperty("worst_line_error_px", std::to_string(worst_line));
  RecordProperty("worst_endpoint_error_px", std::to_string(worst_end));
}

TEST(SegmentDetector, SmoothedFrameIsKeptForEvidenceChecks) {
  constexpr int kW = 160, kH = 120;
  SegmentDetector detector(Options(kW, kH));
  FixedVector<Segment> segs(detector.options().max_segments);
  EXPECT_EQ(detector.smoothed().pixels, nullptr);  // nothing before the first frame
  const TestImage img = Render(kW, kH, {{Rectangle(80, 60, 60, 40, 0.3), 170.0}}, 90.0, 0.0, 1, 8);
  ASSERT_EQ(detector.Detect(img.view(), segs), DetectStatus::kOk);
  const SmoothedFrame f = detector.smoothed();
  ASSERT_NE(f.pixels, nullptr);
  EXPECT_EQ(f.width, kW);
  EXPECT_EQ(f.height, kH);
  EXPECT_GE(f.edge_step_grey, detector.options().min_gradient - 1e-3f);
  // 16 x grey away from the edges: background at the corner, the rectangle at its centre.
  EXPECT_NEAR(f.pixels[5 * kW + 5], 16 * 90, 16);
  EXPECT_NEAR(f.pixels[60 * kW + 80], 16 * 170, 16);
  EXPECT_EQ(detector.Detect(ImageView{}, segs), DetectStatus::kEmptyImage);
  EXPECT_EQ(detector.smoothed().pixels, nullptr);  // a frame that was not searched
}

TEST(SegmentDetector, LongEdgesAtManyAnglesAndOffsets) {
  constexpr int kW = 200, kH = 200;
  SegmentDetector detector(Options(kW, kH));
  FixedVector<Segment> segs(detector.options().max_segments);
  for (double deg = 0.0; deg < 180.0; deg += 7.3) {
    const double a = deg * std::numbers::pi / 180.0;
    const double off = 0.37 * deg / 7.3 - std::floor(0.37 * deg / 7.3);  // sub-pixel phase
    const Pt c{100.0 + off, 100.0 - off};
    // A large square (one side through c at angle a) so that a single straight edge crosses
    // the whole image.
    const double ux = std::cos(a), uy = std::sin(a), nx = -uy, ny = ux;
    const std::vector<Pt> half = {{c.x - 400 * ux, c.y - 400 * uy},
                                  {c.x + 400 * ux, c.y + 400 * uy},
                                  {c.x + 400 * ux + 800 * nx, c.y + 400 * uy + 800 * ny},
                                  {c.x - 400 * ux + 800 * nx, c.y - 400 * uy + 800 * ny}};
    const TestImage img = Render(kW, kH, {{half, 150.0}}, 100.0);
    ASSERT_EQ(detector.Detect(img.view(), segs), DetectStatus::kOk);
    const Match m = FindEdge(segs, half[0], half[1]);
    ASSERT_NE(m.segment, nullptr) << deg << " deg";
    EXPECT_LE(m.line_error, kMaxLineErrorPx) << deg << " deg";
    // The edge runs from border to border; the segment spans (nearly) all of it.
    const double visible = [&] {
      // Length of the line inside the image, by sampling.
      int n = 0;
      for (double t = -400; t <= 400; t += 0.25) {
        const double x = c.x + t * ux, y = c.y + t * uy;
        n += (x >= 0 && y >= 0 && x <= kW - 1 && y <= kH - 1);
      }
      return 0.25 * n;
    }();
    EXPECT_GE(m.segment->length(), visible - 6.0) << deg << " deg";
    const int expected = ExpectedPolarity(*m.segment, {c.x + 5 * nx, c.y + 5 * ny});
    EXPECT_EQ(m.segment->polarity, expected) << deg << " deg";
  }
}

TEST(SegmentDetector, PolarityFollowsTheLeftNormal) {
  // Bright on the left half: a vertical edge at x = 49.75.
  constexpr int kW = 100, kH = 80;
  SegmentDetector detector(Options(kW, kH));
  FixedVector<Segment> segs(detector.options().max_segments);
  const TestImage img =
      Render(kW, kH, {{{{-10, -10}, {49.75, -10}, {49.75, 90}, {-10, 90}}, 200.0}}, 50.0);
  ASSERT_EQ(detector.Detect(img.view(), segs), DetectStatus::kOk);
  ASSERT_EQ(segs.size(), 1u);
  const Segment& s = segs[0];
  EXPECT_NEAR(s.x1, 49.75, kMaxLineErrorPx);
  EXPECT_NEAR(s.x2, 49.75, kMaxLineErrorPx);
  // Left of (x1,y1)->(x2,y2) is the side of (dy, -dx): brighter there <=> polarity +1.
  const double nx = s.dy(), ny = -s.dx();
  const int expected = nx < 0 ? 1 : -1;  // bright region is at smaller x
  (void)ny;
  EXPECT_EQ(s.polarity, expected);
  EXPECT_NEAR(s.contrast, 150.0, 15.0);
  // Canonical orientation: left to right, top to bottom when vertical.
  EXPECT_TRUE(s.x2 > s.x1 || (s.x2 == s.x1 && s.y2 >= s.y1));
}

TEST(SegmentDetector, EdgeBrokenByAGapIsMerged) {
  // A horizontal step at y = 60.3 from x = 20 to 280, interrupted by a small dark blob
  // (3 x 12 px) across it at x = 150.
  constexpr int kW = 300, kH = 120;
  SegmentDetector detector(Options(kW, kH));
  FixedVector<Segment> segs(detector.options().max_segments);
  const std::vector<Shape> scene = {
      {{{20, 60.3}, {280, 60.3}, {280, 200}, {20, 200}}, 160.0},
      {{{148.5, 54.3}, {151.5, 54.3}, {151.5, 66.3}, {148.5, 66.3}}, 90.0},
  };
  const TestImage img = Render(kW, kH, scene, 90.0);
  ASSERT_EQ(detector.Detect(img.view(), segs), DetectStatus::kOk);
  const Match m = FindEdge(segs, {20, 60.3}, {280, 60.3});
  ASSERT_NE(m.segment, nullptr);
  EXPECT_GT(m.coverage, 0.97) << "the two halves were not merged into one segment";
  EXPECT_LE(m.line_error, kMaxLineErrorPx);
  // And nothing else lies along that line.
  int along = 0;
  for (const Segment& s : segs)
    if (std::fabs(s.y1 - 60.3) < 1.5 && std::fabs(s.y2 - 60.3) < 1.5) ++along;
  EXPECT_EQ(along, 1);
  // Without merging the same image gives two pieces.
  SegmentDetectorOptions no_merge = Options(kW, kH);
  no_merge.merge_max_gap_px = 0;
  no_merge.merge_max_bridge_px = 0;
  SegmentDetector plain(no_merge);
  ASSERT_EQ(plain.Detect(img.view(), segs), DetectStatus::kOk);
  EXPECT_LT(FindEdge(segs, {20, 60.3}, {280, 60.3}).coverage, 0.6);
}

TEST(SegmentDetector, LowContrastEdgesInNoiseAreKept) {
  // 8 grey levels, noise sigma 1.
  constexpr int kW = 320, kH = 240;
  SegmentDetector detector(Options(kW, kH));
  FixedVector<Segment> segs(detector.options().max_segments);
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const auto rect = Rectangle(160, 120, 150, 100, 0.3 * seed);
    const TestImage img = Render(kW, kH, {{rect, 128.0}}, 120.0, 1.0, seed);
    ASSERT_EQ(detector.Detect(img.view(), segs), DetectStatus::kOk);
    for (int e = 0; e < 4; ++e) {
      const Match m = FindEdge(segs, rect[e], rect[(e + 1) % 4]);
      ASSERT_NE(m.segment, nullptr) << "seed " << seed << " edge " << e;
      EXPECT_GT(m.coverage, 0.8) << "seed " << seed << " edge " << e;
      EXPECT_LE(m.line_error, kMaxNoisyLineErrorPx) << "seed " << seed << " edge " << e;
      EXPECT_NEAR(m.segment->contrast, 8.0, 2.0) << "seed " << seed << " edge " << e;
    }
    EXPECT_LE(segs.size(), 4u + kMaxNoiseSegments) << "seed " << seed;
  }
}

TEST(SegmentDetector, PureNoiseGivesNoSegments) {
  constexpr int kW = 320, kH = 240;
  SegmentDetector detector(Options(kW, kH));
  FixedVector<Segment> segs(detector.options().max_segments);
  for (double sigma : {0.0, 1.0, 3.0, 8.0}) {
    for (unsigned seed = 1; seed <= 2; ++seed) {
      const TestImage img = Render(kW, kH, {}, 128.0, sigma, seed);
      ASSERT_EQ(detector.Detect(img.view(), segs), DetectStatus::kOk);
      EXPECT_LE(static_cast<int>(segs.size()), kMaxNoiseSegments)
          << "sigma " << sigma << " seed " << seed;
    }
  }
}

TEST(SegmentDetector, StrideLargerThanWidthGivesTheSameSegments) {
  constexpr int kW = 203, kH = 151;
  SegmentDetector detector(Options(kW, kH));
  FixedVector<Segment> a(detector.options().max_segments), b(detector.options().max_segments);
  const std::vector<Shape> scene = {{Rectangle(100, 75, 90, 60, 0.4), 180.0},
                                    {Rectangle(60, 50, 30, 40, 1.1), 40.0}};
  const TestImage tight = Render(kW, kH, scene, 100.0, 0.5, 3, 0);
  const TestImage padded = Render(kW, kH, scene, 100.0, 0.5, 3, 45);
  ASSERT_EQ(padded.stride, kW + 45);
  // Same pixels in both (the padding garbage has its own random stream).
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      ASSERT_EQ(tight.view().at(x, y), padded.view().at(x, y));
  ASSERT_EQ(detector.Detect(tight.view(), a), DetectStatus::kOk);
  ASSERT_EQ(detector.Detect(padded.view(), b), DetectStatus::kOk);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GE(a.size(), 8u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].x1, b[i].x1);
    EXPECT_EQ(a[i].y1, b[i].y1);
    EXPECT_EQ(a[i].x2, b[i].x2);
    EXPECT_EQ(a[i].y2, b[i].y2);
    EXPECT_EQ(a[i].polarity, b[i].polarity);
  }
}

TEST(SegmentDetector, ReportsEmptyAndTooLargeImages) {
  SegmentDetector detector(Options(100, 80));
  FixedVector<Segment> segs(detector.options().max_segments);
  ASSERT_TRUE(segs.push_back(Segment{}));
  EXPECT_EQ(detector.Detect(ImageView{}, segs), DetectStatus::kEmptyImage);
  EXPECT_TRUE(segs.empty());
  const TestImage wide = Render(101, 50, {{Rectangle(50, 25, 40, 20, 0.2), 200.0}}, 50.0);
  EXPECT_EQ(detector.Detect(wide.view(), segs), DetectStatus::kImageTooLarge);
  EXPECT_TRUE(segs.empty());
  const TestImage tall = Render(60, 81, {{Rectangle(30, 40, 40, 20, 0.2), 200.0}}, 50.0);
  EXPECT_EQ(detector.Detect(tall.view(), segs), DetectStatus::kImageTooLarge);
  // Exactly the maximum is fine.
  const TestImage max = Render(100, 80, {{Rectangle(50, 40, 50, 30, 0.2), 200.0}}, 50.0);
  EXPECT_EQ(detector.Detect(max.view(), segs), DetectStatus::kOk);
  EXPECT_EQ(segs.size(), 4u);
  EXPECT_STREQ(ToString(DetectStatus::kImageTooLarge), "image too large");
}

TEST(SegmentDetector, ReportsTooManySegmentsAndKeepsTheCapacity) {
  constexpr int kW = 320, kH = 240;
  SegmentDetectorOptions o = Options(kW, kH);
  o.max_segments = 5;
  SegmentDetector detector(o);
  FixedVector<Segment> segs(5);
  std::vector<Shape> scene;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 3; ++j)
      scene.push_back({Rectangle(45 + 75 * i, 45 + 75 * j, 40, 40, 0.1 * (i + j)), 200.0});
  const TestImage img = Render(kW, kH, scene, 60.0);
  EXPECT_EQ(detector.Detect(img.view(), segs), DetectStatus::kTooManySegments);
  EXPECT_EQ(segs.size(), 5u);
  // With room for all, the same image is fine and has the 48 sides.
  SegmentDetector roomy(Options(kW, kH));
  FixedVector<Segment> all(roomy.options().max_segments);
  EXPECT_EQ(roomy.Detect(img.view(), all), DetectStatus::kOk);
  EXPECT_EQ(all.size(), 48u);
}

TEST(SegmentDetector, OptionsAreValidated) {
  std::string why;
  EXPECT_TRUE(SegmentDetectorOptions{}.IsValid(&why)) << why;
  auto invalid = [](auto mutate, const char* field) {
    SegmentDetectorOptions o;
    mutate(o);
    std::string error;
    EXPECT_FALSE(o.IsValid(&error)) << field;
    EXPECT_NE(error.find(field), std::string::npos) << error;
  };
  invalid([](auto& o) { o.max_width = 0; }, "max_width");
  invalid([](auto& o) { o.max_height = -3; }, "max_height");
  invalid([](auto& o) { o.max_segments = 0; }, "max_segments");
  invalid([](auto& o) { o.min_length_px = 1.0f; }, "min_length_px");
  invalid([](auto& o) { o.min_length_px = std::nanf(""); }, "min_length_px");
  invalid([](auto& o) { o.min_gradient = 0.0f; }, "min_gradient");
  invalid([](auto& o) { o.anchor_factor = 0.5f; }, "anchor_factor");
  invalid([](auto& o) { o.anchor_scan_interval = 0; }, "anchor_scan_interval");
  invalid([](auto& o) { o.line_fit_tolerance_px = 0.1f; }, "line_fit_tolerance_px");
  invalid([](auto& o) { o.merge_max_gap_px = -1.0f; }, "merge_max_gap_px");
  invalid([](auto& o) { o.max_log10_nfa = INFINITY; }, "max_log10_nfa");
  invalid([](auto& o) { o.smoothing = 3; }, "smoothing");
  invalid([](auto& o) { o.max_candidates = -1; }, "max_candidates");
  EXPECT_FALSE(SegmentDetectorOptions{.max_width = 0}.IsValid(nullptr));  // no error string
}

TEST(SegmentDetector, MovesKeepTheirState) {
  const TestImage img = Render(120, 90, {{Rectangle(60, 45, 60, 40, 0.3), 200.0}}, 50.0);
  SegmentDetector a(Options(120, 90));
  SegmentDetector b(std::move(a));
  FixedVector<Segment> segs(b.options().max_segments);
  EXPECT_EQ(b.Detect(img.view(), segs), DetectStatus::kOk);
  EXPECT_EQ(segs.size(), 4u);
  SegmentDetector c(Options(10, 10));
  c = std::move(b);
  EXPECT_EQ(c.options().max_width, 120);
  EXPECT_EQ(c.Detect(img.view(), segs), DetectStatus::kOk);
  EXPECT_EQ(segs.size(), 4u);
}

TEST(SegmentDetector, SmoothingChoicesAllFindCleanEdges) {
  const auto rect = Rectangle(100, 80, 90, 70, 0.7);
  const TestImage img = Render(200, 160, {{rect, 200.0}}, 70.0);
  for (int smoothing : {-1, 0, 1, 2}) {
    const FixedVector<Segment> segs = DetectWithSmoothing(img, smoothing);
    EXPECT_EQ(segs.size(), 4u) << "smoothing " << smoothing;
    for (int e = 0; e < 4; ++e) {
      const Match m = FindEdge(segs, rect[e], rect[(e + 1) % 4]);
      ASSERT_NE(m.segment, nullptr) << "smoothing " << smoothing << " edge " << e;
      EXPECT_LE(m.line_error, kMaxLineErrorPx) << "smoothing " << smoothing;
      EXPECT_LE(m.endpoint_error, kMaxEndpointErrorPx) << "smoothing " << smoothing;
    }
  }
}

// A sharp step that falls between two pixels gives both the same gradient magnitude; neither was
// an anchor, so a noise-free straight edge on the pixel grid gave no segment (a rendered or
// synthetic part). The first of the tied two is the anchor now: one segment per edge, whichever
// side is bright, with every smoothing.
TEST(SegmentDetector, StepsOnThePixelGridAreFound) {
  struct Step {
    bool vertical, bright_first;
  };
  for (const Step step :
       {Step{true, true}, Step{true, false}, Step{false, true}, Step{false, false}}) {
    TestImage img;
    img.width = 200, img.height = 160, img.stride = 200;
    img.pixels.resize(200 * 160);
    for (int y = 0; y < 160; ++y)
      for (int x = 0; x < 200; ++x) {
        const bool first = step.vertical ? x < 100 : y < 80;  // the step at x = 99.5 / y = 79.5
        img.pixels[static_cast<std::size_t>(y * 200 + x)] = first == step.bright_first ? 200 : 70;
      }
    for (int smoothing : {-1, 0, 1, 2}) {
      const FixedVector<Segment> segs = DetectWithSmoothing(img, smoothing);
      ASSERT_EQ(segs.size(), 1u) << step.vertical << step.bright_first << " smoothing "
                                 << smoothing;
      const Segment& s = segs[0];
      if (step.vertical) {
        EXPECT_NEAR(s.x1, 99.5f, 0.05f);
        EXPECT_NEAR(s.x2, 99.5f, 0.05f);
        EXPECT_GT(std::abs(s.y2 - s.y1), 150.0f);
      } else {
        EXPECT_NEAR(s.y1, 79.5f, 0.05f);
        EXPECT_NEAR(s.y2, 79.5f, 0.05f);
        EXPECT_GT(std::abs(s.x2 - s.x1), 190.0f);
      }
    }
  }
}

}  // namespace
}  // namespace tribors
