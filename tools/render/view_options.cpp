#include "tools/render/view_options.hpp"

#include <CLI/CLI.hpp>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>

namespace tribors::tools {

void AddViewRangeOptions(CLI::App* cmd, ViewRangeArgs* a) {
  cmd->add_option("--azimuth", a->azimuth, "azimuth range A:B [deg] (default 0:360)");
  cmd->add_option("--elevation", a->elevation,
                  "elevation range A:B [deg] within -90:90 (default -90:90)");
  cmd->add_option("--roll", a->roll,
                  "roll range A:B [deg] about the optical axis (default -180:180)");
  cmd->add_option("--distance", a->distance,
                  "camera distance range MIN:MAX [m] (default: from the model size)");
  cmd->add_option("--up", a->up, "model axis of elevation +90: x, y, z, -x, -y, -z (default z)");
}

void AddSeedOption(CLI::App* cmd, std::uint64_t* seed, const std::string& help) {
  cmd->add_option_function<std::string>(
      "--seed",
      [seed](const std::string& text) {
        std::uint64_t v = 0;
        const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
        if (ec != std::errc() || end != text.data() + text.size())
          BadOption("--seed", text, "a whole number in 0..18446744073709551615");
        *seed = v;
      },
      help);
}

void BadOption(const std::string& option, const std::string& value, const std::string& expected) {
  throw CLI::ValidationError(option, "expected " + expected + ", got '" + value + "'");
}

void BadOption(const std::string& option, double value, const std::string& expected) {
  char text[64];
  const auto r = std::to_chars(text, text + sizeof text, value);
  BadOption(option, std::string(text, r.ptr), expected);
}

double ParseNumber(const std::string& option, const std::string& all, const std::string& s,
                   const std::string& expected) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size() || errno != 0 || !std::isfinite(v))
    BadOption(option, all, expected);
  return v;
}

std::pair<double, double> ParseRange(const std::string& option, const std::string& value,
                                     const std::string& expected) {
  const auto colon = value.find(':');
  const std::string a = value.substr(0, colon);
  const std::string b = colon == std::string::npos ? a : value.substr(colon + 1);
  const double lo = ParseNumber(option, value, a, expected);
  const double hi = ParseNumber(option, value, b, expected);
  if (lo > hi) BadOption(option, value, expected + " with A <= B");
  return {lo, hi};
}

Eigen::Vector3d ParseUp(const std::string& value) {
  static const std::pair<const char*, Eigen::Vector3d> kAxes[] = {
      {"x", Eigen::Vector3d::UnitX()},   {"y", Eigen::Vector3d::UnitY()},
      {"z", Eigen::Vector3d::UnitZ()},   {"-x", -Eigen::Vector3d::UnitX()},
      {"-y", -Eigen::Vector3d::UnitY()}, {"-z", -Eigen::Vector3d::UnitZ()}};
  for (const auto& [name, axis] : kAxes)
    if (value == name) return axis;
  BadOption("--up", value, "one of x, y, z, -x, -y, -z");
}

ViewRange ParseViewAngles(const ViewRangeArgs& a) {
  ViewRange range;
  range.up = ParseUp(a.up);
  if (!a.azimuth.empty()) {
    std::tie(range.azimuth_min_deg, range.azimuth_max_deg) =
        ParseRange("--azimuth", a.azimuth, "A:B degrees");
    if (range.azimuth_max_deg - range.azimuth_min_deg > 360 || range.azimuth_min_deg < -720 ||
        range.azimuth_max_deg > 720)
      BadOption("--azimuth", a.azimuth, "a range of at most 360 degrees within -720:720");
  }
  if (!a.elevation.empty()) {
    std::tie(range.elevation_min_deg, range.elevation_max_deg) =
        ParseRange("--elevation", a.elevation, "A:B degrees");
    if (range.elevation_min_deg < -90 || range.elevation_max_deg > 90)
      BadOption("--elevation", a.elevation, "degrees within -90:90");
  }
  if (!a.roll.empty()) {
    std::tie(range.roll_min_deg, range.roll_max_deg) = ParseRange("--roll", a.roll, "A:B degrees");
    if (range.roll_max_deg - range.roll_min_deg > 360 || range.roll_min_deg < -720 ||
        range.roll_max_deg > 720)
      BadOption("--roll", a.roll, "a range of at most 360 degrees within -720:720");
  }
  if (!a.distance.empty()) {
    std::tie(range.distance_min_m, range.distance_max_m) =
        ParseRange("--distance", a.distance, "MIN:MAX metres");
    // 1e-300 made the poses NaN, 1e155 overflowed them; a model holds up to 1e6 m.
    if (!(range.distance_min_m >= 1e-4 && range.distance_max_m <= 1e6))
      BadOption("--distance", a.distance, "MIN:MAX metres within 0.0001:1000000");
  }
  return range;
}

ViewRange ResolveViewRange(const ViewRangeArgs& a, const Wireframe& model, const Camera& camera) {
  ViewRange range = ParseViewAngles(a);
  range.centre = 0.5 * (model.BoundsMin() + model.BoundsMax());
  if (a.distance.empty()) {
    double radius = 0;
    for (const auto& v : model.vertices)
      radius = std::max(radius, (v - range.centre).norm());
    std::tie(range.distance_min_m, range.distance_max_m) = DefaultDistanceRange(camera, radius);
  }
  return range;
}

}  // namespace tribors::tools
