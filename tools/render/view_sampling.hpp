#pragma once
/// Camera poses around a model: sampled over a patch of the view sphere, a deterministic
/// Fibonacci lattice on the same patch, and the poses text file of the tools.
///
/// A view is given by azimuth and elevation of the camera position seen from the model's centre,
/// a roll about the optical axis and a distance. With the orthonormal basis (e1, e2, up) of
/// ViewBasis(up), the camera sits at
///   centre + distance (cos(el) cos(az) e1 + cos(el) sin(az) e2 + sin(el) up)
/// looking at the centre, with the direction of increasing elevation pointing up in the image
/// (-y) before the roll; the roll then turns the image of the model about the optical axis,
/// positive from the image x axis towards the image y axis (clockwise on screen):
/// camera_from_model = Rz(roll) * LookAt(...).

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"

namespace tribors::tools {

struct ViewRange {
  double azimuth_min_deg = 0, azimuth_max_deg = 360;       ///< max - min <= 360
  double elevation_min_deg = -90, elevation_max_deg = 90;  ///< within [-90, 90]
  double roll_min_deg = -180, roll_max_deg = 180;          ///< max - min <= 360
  double distance_min_m = 0.5, distance_max_m = 1.0;       ///< [m] 0 < min <= max
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();        ///< [m] looked-at point, model frame
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();           ///< elevation +90 direction, model frame

  /// False and a reason naming the field (`azimuth`, `elevation`, `roll`, `distance`, `up`).
  [[nodiscard]] bool IsValid(std::string* error) const;
};

struct ViewAngles {
  double azimuth_deg = 0, elevation_deg = 0, roll_deg = 0, distance_m = 1;
};

/// (e1, e2, up/|up|): a right-handed orthonormal basis with e1 the model axis (x, else y)
/// least aligned with `up`, projected.
Eigen::Matrix3d ViewBasis(const Eigen::Vector3d& up);

/// camera_from_model of one view.
Pose ViewPose(const Eigen::Vector3d& centre, const Eigen::Vector3d& up, const ViewAngles& view);
/// The view of a pose whose optical axis passes through `centre` (inverse of ViewPose; azimuth
/// and roll in (-180, 180]).
ViewAngles ViewOfPose(const Pose& camera_from_model, const Eigen::Vector3d& centre,
                      const Eigen::Vector3d& up);

/// Distances [m] at which a sphere of `radius_m` spans 70% (near) and 40% (far) of the smaller
/// image side: the default distance range of `tribors render`.
std::pair<double, double> DefaultDistanceRange(const Camera& camera, double radius_m);

/// `n` random views, uniform over the area of the sphere patch (azimuth uniform, sin(elevation)
/// uniform), roll and distance uniform in their ranges. Deterministic for a seed. Throws
/// std::invalid_argument when the range is not valid.
std::vector<Pose> SampleViews(const ViewRange& range, int n, std::uint64_t seed);
/// `n` views on a Fibonacci lattice of the same patch (equal-area rows in sin(elevation), golden
/// angle steps in azimuth), at the middle roll and distance of the ranges.
std::vector<Pose> FibonacciViews(const ViewRange& range, int n);

/// One line of a poses file: `[frame] tx ty tz rx ry rz`, camera-from-model, metres, axis-angle
/// rvec in radians (OpenCV's convention); `#` starts a comment.
struct PoseRecord {
  int frame = 0;  ///< the file's frame number, or the record's index when the line has none
  Pose camera_from_model;
};

/// Throws InputError `file:line: what is wrong` for a malformed line (also a rotation vector
/// whose length overflows, or a frame number given twice: a line without one is frame N of the
/// file's N-th pose, counting from 0), `file: ...` when the file cannot be read or holds no pose.
std::vector<PoseRecord> ReadPoses(const std::string& path);
/// Writes `frame tx ty tz rx ry rz` lines (shortest round-trip decimal form) after a comment
/// header. Throws InputError when the file cannot be written.
void WritePoses(const std::string& path, std::span<const PoseRecord> poses);

}  // namespace tribors::tools
