#pragma once
/// Grading of recognized poses against reference poses (`tribors eval`).
///
/// A pose is correct when the maximum reprojection error of the model's vertices, between the
/// estimated and the reference pose, is at most `max_reprojection_px`. Symmetric objects are
/// graded modulo their symmetries: the estimate is compared with the reference composed with
/// every symmetry rotation (about the model's bounding-box centre) and the best one counts.

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "core/wireframe/wireframe.hpp"

namespace tribors::tools {

enum class Symmetry { kNone, kCube };

/// "none" or "cube"; throws CLI::ValidationError naming --symmetry otherwise.
Symmetry ParseSymmetry(const std::string& s);

/// The rotations of a symmetry group, as model-frame rotations about the origin (1 for none,
/// the 24 proper rotations of the cube).
std::vector<Eigen::Matrix3d> SymmetryRotations(Symmetry s);

struct PoseError {
  double max_reprojection_px = 0;  ///< over all model vertices
  double rotation_deg = 0;
  double translation_pct = 0;  ///< |t_est - t_ref| / |t_ref| * 100
};

/// Errors of `estimate` against `reference`, the best over the symmetry rotations (each applied
/// about `centre`, model frame).
PoseError ComparePoses(const Pose& estimate, const Pose& reference, const Wireframe& model,
                       const Camera& camera, std::span<const Eigen::Matrix3d> symmetries,
                       const Eigen::Vector3d& centre);

/// A wrong start for `tribors eval --wrong-starts`: a name and the pose.
struct WrongStart {
  const char* name;
  Pose pose;
};

/// Wrong-but-close starts around `reference` for testing the verifier: `size` is the object's
/// largest bounding-box extent. Twelve rotations of 20 and 30 deg about the object's centre
/// (model x, y, z, -x, -y and the x-y diagonal) and ten moves in the camera frame: +-0.5 size
/// across the image in x, y and diagonally, 0.3 size diagonally both ways, 0.24 size in x and
/// +-1 size in depth. Each moves some vertex by several pixels at the working distances; a
/// verifier should refine it back onto the object or reject it.
std::vector<WrongStart> WrongStarts(const Pose& reference, const Eigen::Vector3d& centre,
                                    double size);

/// Viewing direction of a pose: the camera centre seen from the object centre, model frame
/// (unit vector).
Eigen::Vector3d ViewDirection(const Pose& camera_from_model, const Eigen::Vector3d& centre);

/// The frame number of an image file: the last run of digits in its file name stem
/// ("image0042.pgm" -> 42); -1 when it has none.
int FrameNumberOf(const std::string& path);

/// Percentile (0..100) of values by linear interpolation; 0 for none.
double Percentile(std::vector<double> values, double pct);

}  // namespace tribors::tools
