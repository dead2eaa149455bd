#include "tools/eval/pose_eval.hpp"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>

namespace tribors::tools {

Symmetry ParseSymmetry(const std::string& s) {
  if (s == "none") return Symmetry::kNone;
  if (s == "cube") return Symmetry::kCube;
  throw CLI::ValidationError("--symmetry", "expected auto, none or cube, got '" + s + "'");
}

std::vector<Eigen::Matrix3d> SymmetryRotations(Symmetry s) {
  std::vector<Eigen::Matrix3d> out;
  if (s == Symmetry::kNone) {
    out.push_back(Eigen::Matrix3d::Identity());
    return out;
  }
  // Signed permutation matrices with determinant +1.
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& p : perms)
    for (int signs = 0; signs < 8; ++signs) {
      Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
      for (int r = 0; r < 3; ++r)
        m(r, p[r]) = (signs >> r) & 1 ? -1.0 : 1.0;
      if (m.determinant() > 0) out.push_back(m);
    }
  return out;
}

Eigen::Vector3d ViewDirection(const Pose& camera_from_model, const Eigen::Vector3d& centre) {
  return (camera_from_model.inverse().t - centre).normalized();
}

PoseError ComparePoses(const Pose& est, const Pose& ref, const Wireframe& model,
                       const Camera& camera, std::span<const Eigen::Matrix3d> symmetries,
                       const Eigen::Vector3d& centre) {
  PoseError best;
  best.max_reprojection_px = std::numeric_limits<double>::infinity();
  for (const Eigen::Matrix3d& S : symmetries) {
    // reference * (x -> S (x - c) + c): the same image for a symmetric object.
    Pose sym;
    sym.R = S;
    sym.t = centre - S * centre;
    const Pose r = ref * sym;
    double worst = 0;
    for (const Eigen::Vector3d& v : model.vertices) {
      const Eigen::Vector3d pe = est.apply(v), pr = r.apply(v);
      if (pe.z() <= 0 || pr.z() <= 0) {
        worst = std::numeric_limits<double>::infinity();
        break;
      }
      worst = std::max(worst, (camera.Project(pe) - camera.Project(pr)).norm());
    }
    if (worst < best.max_reprojection_px) {
      best.max_reprojection_px = worst;
      best.rotation_deg = RotationAngle(est.R, r.R) * 180.0 / std::numbers::pi;
      best.translation_pct = 100.0 * (est.t - r.t).norm() / std::max(r.t.norm(), 1e-12);
    }
  }
  return best;
}

std::vector<WrongStart> WrongStarts(const Pose& ref, const Eigen::Vector3d& centre, double size) {
  std::vector<WrongStart> out;
  struct Move {
    const char* name;
    double x, y, z;  // in units of size, camera frame
  };
  for (const Move& m :
       {Move{"x+0.5", 0.5, 0, 0}, Move{"y+0.5", 0, 0.5, 0}, Move{"x-0.5 y+0.5", -0.5, 0.5, 0},
        Move{"x-0.5", -0.5, 0, 0}, Move{"y-0.5", 0, -0.5, 0}, Move{"x+0.3 y+0.3", 0.3, 0.3, 0},
        Move{"x-0.3 y-0.3", -0.3, -0.3, 0}, Move{"x+0.24", 0.24, 0, 0}, Move{"z+1", 0, 0, 1},
        Move{"z-1", 0, 0, -1}}) {
    Pose p = ref;
    p.t += size * Eigen::Vector3d(m.x, m.y, m.z);
    out.push_back({m.name, p});
  }
  // Model-frame axes, each turned by 30 and by 20 deg about the object's centre.
  static const char* const kTurns[6][2] = {{"rx 30", "rx 20"},   {"ry 30", "ry 20"},
                                           {"rz 30", "rz 20"},   {"r-x 30", "r-x 20"},
                                           {"r-y 30", "r-y 20"}, {"rxy 30", "rxy 20"}};
  const Eigen::Vector3d axes[6] = {{1, 0, 0},  {0, 1, 0},  {0, 0, 1},
                                   {-1, 0, 0}, {0, -1, 0}, {1, 1, 0}};
  for (int i = 0; i < 6; ++i)
    for (int k = 0; k < 2; ++k) {
      const double deg = k == 0 ? 30 : 20;
      Pose p;
      p.R =
          ref.R *
          Eigen::AngleAxisd(deg * std::numbers::pi / 180, axes[i].normalized()).toRotationMatrix();
      p.t = ref.apply(centre) - p.R * centre;
      out.push_back({kTurns[i][k], p});
    }
  return out;
}

int FrameNumberOf(const std::string& path) {
  const std::string stem = std::filesystem::path(path).stem().string();
  int end = static_cast<int>(stem.size()) - 1;
  while (end >= 0 && !std::isdigit(static_cast<unsigned char>(stem[end])))
    --end;
  if (end < 0) return -1;
  int begin = end;
  while (begin > 0 && std::isdigit(static_cast<unsigned char>(stem[begin - 1])))
    --begin;
  if (end - begin >= 9) return -1;
  return std::stoi(stem.substr(begin, end - begin + 1));
}

double Percentile(std::vector<double> v, double pct) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(pct, 0.0, 100.0) / 100.0 * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

}  // namespace tribors::tools
