#include "tools/render/view_sampling.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/render/random.hpp"

namespace tribors::tools {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Matrix3d RotZ(double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  Eigen::Matrix3d r;
  r << c, -s, 0, s, c, 0, 0, 0, 1;
  return r;
}

double Wrap180(double deg) {
  double d = std::fmod(deg, 360.0);
  if (d <= -180) d += 360;
  if (d > 180) d -= 360;
  return d;
}

void CheckRange(const ViewRange& r) {
  std::string why;
  if (!r.IsValid(&why)) throw std::invalid_argument("view range: " + why);
}

std::string Format(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

}  // namespace

bool ViewRange::IsValid(std::string* error) const {
  auto fail = [error](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  auto finite = [](double a, double b) { return std::isfinite(a) && std::isfinite(b); };
  if (!finite(azimuth_min_deg, azimuth_max_deg) || azimuth_min_deg > azimuth_max_deg ||
      azimuth_max_deg - azimuth_min_deg > 360)
    return fail("azimuth: expected min <= max degrees spanning at most 360");
  if (!finite(elevation_min_deg, elevation_max_deg) || elevation_min_deg > elevation_max_deg ||
      elevation_min_deg < -90 || elevation_max_deg > 90)
    return fail("elevation: expected -90 <= min <= max <= 90 degrees");
  if (!finite(roll_min_deg, roll_max_deg) || roll_min_deg > roll_max_deg ||
      roll_max_deg - roll_min_deg > 360)
    return fail("roll: expected min <= max degrees spanning at most 360");
  if (!finite(distance_min_m, distance_max_m) || !(distance_min_m > 0) ||
      distance_min_m > distance_max_m)
    return fail("distance: expected 0 < min <= max metres");
  if (!centre.allFinite()) return fail("centre: expected finite coordinates");
  if (!up.allFinite() || up.norm() < 1e-12) return fail("up: expected a non-zero vector");
  return true;
}

Eigen::Matrix3d ViewBasis(const Eigen::Vector3d& up) {
  const Eigen::Vector3d e3 = up.normalized();
  const Eigen::Vector3d axis =
      std::abs(e3.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d e1 = (axis - axis.dot(e3) * e3).normalized();
  Eigen::Matrix3d b;
  b.col(0) = e1;
  b.col(1) = e3.cross(e1);
  b.col(2) = e3;
  return b;
}

Pose ViewPose(const Eigen::Vector3d& centre, const Eigen::Vector3d& up, const ViewAngles& view) {
  const Eigen::Matrix3d b = ViewBasis(up);
  const double az = view.azimuth_deg * kDeg, el = view.elevation_deg * kDeg;
  const Eigen::Vector3d dir = std::cos(el) * std::cos(az) * b.col(0) +
                              std::cos(el) * std::sin(az) * b.col(1) + std::sin(el) * b.col(2);
  // Direction of increasing elevation: well defined at the poles too.
  const Eigen::Vector3d image_up = -std::sin(el) * std::cos(az) * b.col(0) -
                                   std::sin(el) * std::sin(az) * b.col(1) + std::cos(el) * b.col(2);
  const Pose base = Pose::LookAt(centre + view.distance_m * dir, centre, image_up);
  const Eigen::Matrix3d rz = RotZ(view.roll_deg * kDeg);
  return {rz * base.R, rz * base.t};
}

ViewAngles ViewOfPose(const Pose& camera_from_model, const Eigen::Vector3d& centre,
                      const Eigen::Vector3d& up) {
  const Eigen::Matrix3d b = ViewBasis(up);
  const Eigen::Vector3d eye = camera_from_model.inverse().t;
  const Eigen::Vector3d v = eye - centre;
  ViewAngles a;
  a.distance_m = v.norm();
  const Eigen::Vector3d local = b.transpose() * v / a.distance_m;
  a.elevation_deg = std::asin(std::clamp(local.z(), -1.0, 1.0)) / kDeg;
  a.azimuth_deg = Wrap180(std::atan2(local.y(), local.x()) / kDeg);
  ViewAngles no_roll = a;
  no_roll.roll_deg = 0;
  const Pose base = ViewPose(centre, up, no_roll);
  const Eigen::Matrix3d rz = camera_from_model.R * base.R.transpose();
  a.roll_deg = Wrap180(std::atan2(rz(1, 0), rz(0, 0)) / kDeg);
  return a;
}

std::pair<double, double> DefaultDistanceRange(const Camera& camera, double radius_m) {
  const double f = std::min(camera.fx(), camera.fy());
  const double side = std::min(camera.width(), camera.height());
  return {2 * radius_m * f / (0.70 * side), 2 * radius_m * f / (0.40 * side)};
}

std::vector<Pose> SampleViews(const ViewRange& range, int n, std::uint64_t seed) {
  CheckRange(range);
  if (n < 0) throw std::invalid_argument("view count: expected >= 0");
  Rng rng(seed);
  const double s0 = std::sin(range.elevation_min_deg * kDeg);
  const double s1 = std::sin(range.elevation_max_deg * kDeg);
  std::vector<Pose> poses;
  poses.reserve(n);
  for (int i = 0; i < n; ++i) {
    ViewAngles v;
    v.azimuth_deg = rng.Uniform(range.azimuth_min_deg, range.azimuth_max_deg);
    v.elevation_deg = std::asin(std::clamp(rng.Uniform(s0, s1), -1.0, 1.0)) / kDeg;
    v.roll_deg = rng.Uniform(range.roll_min_deg, range.roll_max_deg);
    v.distance_m = rng.Uniform(range.distance_min_m, range.distance_max_m);
    // Uniform(a, a) is a; clamp guards the open upper end against rounding.
    v.elevation_deg = std::clamp(v.elevation_deg, range.elevation_min_deg, range.elevation_max_deg);
    poses.push_back(ViewPose(range.centre, range.up, v));
  }
  return poses;
}

std::vector<Pose> FibonacciViews(const ViewRange& range, int n) {
  CheckRange(range);
  if (n < 0) throw std::invalid_argument("view count: expected >= 0");
  const double golden = (3.0 - std::sqrt(5.0)) / 2.0;  // golden angle as a fraction of a turn
  const double s0 = std::sin(range.elevation_min_deg * kDeg);
  const double s1 = std::sin(range.elevation_max_deg * kDeg);
  std::vector<Pose> poses;
  poses.reserve(n);
  for (int i = 0; i < n; ++i) {
    ViewAngles v;
    const double frac = std::fmod(i * golden, 1.0);
    v.azimuth_deg = range.azimuth_min_deg + frac * (range.azimuth_max_deg - range.azimuth_min_deg);
    const double s = s0 + (s1 - s0) * (i + 0.5) / n;
    v.elevation_deg = std::asin(std::clamp(s, -1.0, 1.0)) / kDeg;
    v.roll_deg = 0.5 * (range.roll_min_deg + range.roll_max_deg);
    v.distance_m = 0.5 * (range.distance_min_m + range.distance_max_m);
    poses.push_back(ViewPose(range.centre, range.up, v));
  }
  return poses;
}

std::vector<PoseRecord> ReadPoses(const std::string& path) {
  if (const std::string why = NotARegularFile(path); !why.empty())
    throw InputError(Where(path, 0, why));
  std::ifstream in(path);
  if (!in) throw InputError(Where(path, 0, "cannot open the poses file"));
  std::vector<PoseRecord> records;
  std::map<int, int> first_line;  // frame -> the line it was read from
  std::string line;
  int line_no = 0;
  std::size_t form = 0;  // 6 or 7 fields: the form of the first pose line
  int form_line = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::istringstream tokens(line);
    std::vector<std::string> words;
    for (std::string w; tokens >> w;)
      words.push_back(w);
    if (words.empty()) continue;
    if (words.size() != 6 && words.size() != 7)
      throw InputError(Where(path, line_no,
                             "expected `tx ty tz rx ry rz` (6 numbers, optionally after a frame "
                             "number), got " +
                                 std::to_string(words.size()) + " fields"));
    // One form per file: a line of 6 among lines of 7 is a pose that lost a field (its frame
    // number would be read as tx), not one without a frame number.
    if (form == 0) {
      form = words.size();
      form_line = line_no;
    } else if (words.size() != form) {
      throw InputError(Where(path, line_no,
                             "expected " + std::to_string(form) + " fields as at line " +
                                 std::to_string(form_line) + " (`" + (form == 7 ? "frame " : "") +
                                 "tx ty tz rx ry rz`), got " + std::to_string(words.size()) +
                                 ": a missing or extra number?"));
    }
    PoseRecord rec;
    rec.frame = static_cast<int>(records.size());
    std::size_t first = 0;
    if (words.size() == 7) {
      const std::string& f = words[0];
      int frame = 0;
      const auto res = std::from_chars(f.data(), f.data() + f.size(), frame);
      if (res.ec != std::errc() || res.ptr != f.data() + f.size() || frame < 0)
        throw InputError(
            Where(path, line_no, "frame number '" + f + "': expected an integer >= 0"));
      rec.frame = frame;
      first = 1;
    }
    double v[6];
    for (int k = 0; k < 6; ++k) {
      const std::string& w = words[first + k];
      char* end = nullptr;
      v[k] = std::strtod(w.c_str(), &end);
      if (end != w.c_str() + w.size() || w.empty() || !std::isfinite(v[k]))
        throw InputError(Where(path, line_no, "'" + w + "': expected a finite number"));
    }
    const Eigen::Vector3d t(v[0], v[1], v[2]), rvec(v[3], v[4], v[5]);
    // camera-from-model: the model's origin lies in front of the camera, at a sane distance.
    if (!(v[2] > 0))
      throw InputError(Where(path, line_no,
                             "tz '" + words[first + 2] +
                                 "': expected > 0 (the model's origin in front of the camera)"));
    if (!(t.norm() <= 1e6))
      throw InputError(Where(path, line_no,
                             "translation '" + words[first] + " " + words[first + 1] + " " +
                                 words[first + 2] + "': expected at most 1e6 (CAD units)"));
    // Each number is finite, but the rotation's angle (their length) can still overflow, and
    // the rotation would then be NaN.
    if (!std::isfinite(rvec.norm()))
      throw InputError(Where(path, line_no,
                             "rotation vector '" + words[first + 3] + " " + words[first + 4] + " " +
                                 words[first + 5] + "': expected a finite angle"));
    // Two poses for one frame: the readers keep one pose per frame, so one would be lost.
    if (const auto [it, added] = first_line.emplace(rec.frame, line_no); !added)
      throw InputError(Where(path, line_no,
                             "frame " + std::to_string(rec.frame) + " again (first at line " +
                                 std::to_string(it->second) + ")"));
    rec.camera_from_model = Pose::FromRvecT(rvec, t);
    records.push_back(rec);
  }
  if (in.bad()) throw InputError(Where(path, line_no, "read error"));
  if (records.empty())
    throw InputError(Where(path, 0, "no poses (expected `[frame] tx ty tz rx ry rz` lines)"));
  return records;
}

void WritePoses(const std::string& path, std::span<const PoseRecord> poses) {
  std::ofstream out(path);
  if (!out) throw InputError(Where(path, 0, "cannot write the poses file"));
  out << "# frame tx ty tz rx ry rz: camera-from-model, metres, axis-angle rvec (radians)\n";
  for (const PoseRecord& p : poses) {
    const Eigen::Vector3d r = p.camera_from_model.rvec();
    const Eigen::Vector3d& t = p.camera_from_model.t;
    out << p.frame << ' ' << Format(t.x()) << ' ' << Format(t.y()) << ' ' << Format(t.z()) << ' '
        << Format(r.x()) << ' ' << Format(r.y()) << ' ' << Format(r.z()) << '\n';
  }
  out.flush();
  if (!out) throw InputError(Where(path, 0, "cannot write the poses file"));
}

}  // namespace tribors::tools
