#include "tools/render/background.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace tribors::tools {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kShift = 4;  // sub-pixel bits of OpenCV's drawing functions
constexpr double kOne = 1 << kShift;

cv::Point Fixed(double x, double y) {
  return {static_cast<int>(std::lround(x * kOne)), static_cast<int>(std::lround(y * kOne))};
}

double Grey(Rng& rng) {
  return std::floor(rng.Uniform(0.0, 256.0));
}

/// Size [px] from a log-uniform distribution between lo and hi.
double LogUniform(Rng& rng, double lo, double hi) {
  return lo * std::exp(rng.Uniform() * std::log(hi / lo));
}

void Gradient(cv::Mat& out, double level, double amplitude, double angle) {
  const double w = out.cols, h = out.rows;
  const double half_diag = 0.5 * std::sqrt(w * w + h * h);
  const double gx = amplitude * std::cos(angle) / half_diag,
               gy = amplitude * std::sin(angle) / half_diag;
  for (int y = 0; y < out.rows; ++y) {
    auto* row = out.ptr<std::uint8_t>(y);
    const double base = level + gy * (y - 0.5 * (h - 1)) - gx * 0.5 * (w - 1);
    for (int x = 0; x < out.cols; ++x) {
      const double v = 255.0 * (base + gx * x);
      row[x] = static_cast<std::uint8_t>(std::clamp(v + 0.5, 0.0, 255.0));
    }
  }
}

}  // namespace

void DrawBackground(const BackgroundParams& params, Rng& rng, cv::Mat& out) {
  CV_Assert(out.type() == CV_8UC1 && !out.empty());
  if (!params.clutter) {
    if (params.gradient <= 0) {
      out.setTo(cv::Scalar(std::clamp(std::lround(255.0 * params.level), 0l, 255l)));
    } else {
      Gradient(out, params.level, params.gradient, rng.Uniform(0.0, 2.0 * kPi));
    }
    return;
  }
  const int w = out.cols, h = out.rows;
  // Low-frequency shading: a random level, a gradient and smooth blotches, from a coarse grid.
  {
    const double level = rng.Uniform(0.15, 0.7), amplitude = rng.Uniform(0.0, 0.3);
    const double angle = rng.Uniform(0.0, 2.0 * kPi);
    const double blotch = rng.Uniform(0.0, 0.15);
    constexpr int gw = 8, gh = 6;
    cv::Mat grid(gh, gw, CV_8UC1);
    for (int j = 0; j < gh; ++j) {
      for (int i = 0; i < gw; ++i) {
        const double u = (i + 0.5) / gw - 0.5, v = (j + 0.5) / gh - 0.5;
        const double g = level + amplitude * (u * std::cos(angle) + v * std::sin(angle)) +
                         blotch * rng.Uniform(-1.0, 1.0);
        grid.at<std::uint8_t>(j, i) =
            static_cast<std::uint8_t>(std::clamp(255.0 * g + 0.5, 0.0, 255.0));
      }
    }
    cv::resize(grid, out, out.size(), 0, 0, cv::INTER_CUBIC);
  }
  // Shapes: drawn over a margin around the image so that they also enter from the borders.
  const int n =
      std::max(0, params.clutter_items +
                      static_cast<int>(std::lround(rng.Uniform(-0.3, 0.3) * params.clutter_items)));
  const double margin = 0.1 * std::max(w, h);
  std::vector<cv::Point> pts;
  pts.reserve(16);
  for (int i = 0; i < n; ++i) {
    const double kind = rng.Uniform();
    const double cx = rng.Uniform(-margin, w + margin), cy = rng.Uniform(-margin, h + margin);
    const cv::Scalar grey(Grey(rng));
    if (kind < 0.3) {  // star-shaped polygon
      const int k = rng.UniformInt(3, 7);
      const double r = LogUniform(rng, 8.0, 0.3 * std::max(w, h));
      double angles[7];
      for (int j = 0; j < k; ++j)
        angles[j] = rng.Uniform(0.0, 2.0 * kPi);
      std::sort(angles, angles + k);
      pts.clear();
      for (int j = 0; j < k; ++j) {
        const double a = angles[j];
        const double rr = r * rng.Uniform(0.4, 1.0);
        pts.push_back(Fixed(cx + rr * std::cos(a), cy + rr * std::sin(a)));
      }
      const cv::Point* p = pts.data();
      const int npts = static_cast<int>(pts.size());
      cv::fillPoly(out, &p, &npts, 1, grey, cv::LINE_AA, kShift);
    } else if (kind < 0.45) {  // rotated rectangle
      const double a = LogUniform(rng, 6.0, 0.25 * std::max(w, h));
      const double b = a * rng.Uniform(0.1, 1.0);
      const double t = rng.Uniform(0.0, kPi), c = std::cos(t), s = std::sin(t);
      pts.clear();
      for (const auto& [u, v] : {std::pair{-1, -1}, {1, -1}, {1, 1}, {-1, 1}})
        pts.push_back(
            Fixed(cx + 0.5 * (u * a * c - v * b * s), cy + 0.5 * (u * a * s + v * b * c)));
      const cv::Point* p = pts.data();
      const int npts = 4;
      cv::fillPoly(out, &p, &npts, 1, grey, cv::LINE_AA, kShift);
    } else if (kind < 0.7) {  // straight line
      const double len = LogUniform(rng, 15.0, 0.8 * std::max(w, h));
      const double t = rng.Uniform(0.0, kPi), dx = 0.5 * len * std::cos(t),
                   dy = 0.5 * len * std::sin(t);
      cv::line(out, Fixed(cx - dx, cy - dy), Fixed(cx + dx, cy + dy), grey, rng.UniformInt(1, 3),
               cv::LINE_AA, kShift);
    } else if (kind < 0.88) {  // ellipse blob
      const double a = LogUniform(rng, 4.0, 0.15 * std::max(w, h)), b = a * rng.Uniform(0.3, 1.0);
      cv::ellipse(out, Fixed(cx, cy),
                  cv::Size(static_cast<int>(a * kOne), static_cast<int>(b * kOne)),
                  rng.Uniform(0.0, 180.0), 0, 360, grey, cv::FILLED, cv::LINE_AA, kShift);
    } else {  // stripe patch: parallel lines
      const int k = rng.UniformInt(3, 9);
      const double len = rng.Uniform(20.0, 120.0), gap = rng.Uniform(3.0, 9.0);
      const double t = rng.Uniform(0.0, kPi), c = std::cos(t), s = std::sin(t);
      const int thick = rng.UniformInt(1, 2);
      for (int j = 0; j < k; ++j) {
        const double o = (j - 0.5 * (k - 1)) * gap;
        const double x0 = cx - s * o, y0 = cy + c * o;
        cv::line(out, Fixed(x0 - 0.5 * len * c, y0 - 0.5 * len * s),
                 Fixed(x0 + 0.5 * len * c, y0 + 0.5 * len * s), grey, thick, cv::LINE_AA, kShift);
      }
    }
  }
}

}  // namespace tribors::tools
