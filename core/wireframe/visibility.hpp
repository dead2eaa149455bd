#pragma once
/// Hidden-line removal of a Wireframe for a pose and camera, allocation-free after construction.
///
/// An edge piece is hidden where it lies behind any triangle of the model's own faces (faces the
/// edge belongs to excluded), so self-occlusion of non-convex parts is handled. Each visible piece
/// is reported with its parameter range along the 3D edge and its projection; an edge is a
/// silhouette when its adjacent faces project to the same side of it (or it has only one), an
/// interior crease when they project to opposite sides, and `flat` when its two faces are
/// coplanar (no visible edge in a real image).
///
/// Method (exact for straight edges): in the camera frame, the part of edge P(s) = A + s (B - A)
/// hidden by one triangle is where P(s) lies inside the three planes through the camera centre
/// and the triangle's sides and beyond the triangle's plane by more than the depth tolerance --
/// all linear in s, so one interval per triangle. The union of these intervals is removed from
/// the part of the edge in front of the near plane. A face seen exactly edge-on hides nothing
/// and leaves its edges outlines (kSilhouette); faces seen edge-on or from behind still hide
/// what lies behind them. Triangles are culled by their 2D bounds and nearest depth.
///
/// Convex models (a closed triangle mesh with every vertex on the inner side of every face's
/// plane, e.g. a cube) take a shortcut when the whole model is in front of the near plane and the
/// camera is outside it: an edge is then visible, whole, exactly when one of its two faces faces
/// the camera, so no edge is tested against the triangles.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "core/wireframe/wireframe.hpp"

namespace tribors {

enum class EdgeKind : std::uint8_t { kSilhouette, kCrease, kFlat, kWire /* no faces */ };

struct VisiblePiece {
  std::uint32_t edge = 0;  ///< index into Wireframe::edges
  double s0 = 0, s1 = 1;   ///< visible range along the edge, 0 = vertex a, 1 = vertex b
  Eigen::Vector2d p0, p1;  ///< [px] Camera::Project of the piece's 3D end points
  EdgeKind kind = EdgeKind::kWire;
  /// Lies on a longer visible piece of another edge (MarkCoincident): in an image the two are one
  /// edge, e.g. the near and far edges of a face seen edge-on. Not matched or counted by itself.
  bool coincident = false;
};

/// Marks each visible (not flat) piece whose end points both lie within `max_distance_px` of the
/// line of a longer visible piece of another edge, nearly parallel to it (`max_angle_deg`) and
/// overlapping it by at least half its own length: one image edge can only be matched once, so
/// without this a face seen edge-on would count an edge that no segment can explain. Clears the
/// mark on all other pieces. O(n^2), allocates nothing.
void MarkCoincident(std::span<VisiblePiece> pieces, double max_distance_px, double max_angle_deg);

class Visibility {
 public:
  /// Copies what it needs from `model` (a Finalize()d wireframe) into flat arrays; all memory is
  /// allocated here. `depth_tolerance_m` [m]: how far behind a triangle's plane a point must lie
  /// to be hidden by it, so that edges lying on (or touching) a face are not hidden by it;
  /// negative selects kDepthToleranceRel x the model diameter. `convex_shortcut` false: always
  /// the general method (the shortcut's tests compare the two).
  explicit Visibility(const Wireframe& model, double depth_tolerance_m = -1.0,
                      bool convex_shortcut = true);

  /// Visible pieces of all edges for `camera_from_model`. Edge parts behind the camera's near
  /// plane (z < near_m) are clipped. Pieces shorter than `min_length_px` are dropped. Writes at
  /// most out.size() pieces; returns the number written, or -1 when `out` was too small (the
  /// first out.size() pieces are still valid). Allocates nothing.
  int Compute(const Pose& camera_from_model, const Camera& camera, std::span<VisiblePiece> out,
              double min_length_px = 0.5, double near_m = 1e-3);

  /// Upper bound on the number of pieces Compute() can produce (size `out` with it).
  [[nodiscard]] std::size_t MaxPieces() const;

  /// The depth tolerance in use [m].
  [[nodiscard]] double depth_tolerance() const { return depth_tol_m_; }

  /// True when Compute() takes the convex shortcut where it applies (see above).
  [[nodiscard]] bool convex() const { return convex_; }

  /// Default depth tolerance relative to the model diameter.
  static constexpr double kDepthToleranceRel = 1e-4;
  /// Two faces whose half-planes meet within this angle of 180 degrees are coplanar (kFlat).
  static constexpr double kFlatAngleDeg = 1.0;

 private:
  struct EdgeData {
    std::uint32_t a = 0, b = 0;
    std::int32_t face0 = kNoFace, face1 = kNoFace;
    int num_faces = 0;                 ///< 0, 1 or 2 recorded faces
    bool flat = false;                 ///< two coplanar faces on opposite sides
    Eigen::Vector3d inward0{0, 0, 0};  ///< unit direction from the edge into face0 (model frame)
    Eigen::Vector3d inward1{0, 0, 0};
  };
  struct TriData {
    std::array<std::uint32_t, 3> v{};
    std::int32_t face = 0;
  };
  /// Per-pose data of one triangle in the camera frame.
  struct TriScratch {
    std::array<Eigen::Vector3d, 3> cone;  ///< unit normals of the planes through the camera
                                          ///< centre and each side; inside >= 0
    Eigen::Vector3d normal;               ///< unit, pointing away from the camera
    double offset = 0;                    ///< normal . x = offset on the plane, > 0
    double zmin = 0;                      ///< [m] nearest vertex depth
    double box[4] = {0, 0, 0, 0};         ///< normalized-coordinate bounds x0, y0, x1, y1
    bool valid = false;                   ///< false when seen exactly edge-on
    bool boxed = false;                   ///< all vertices in front of the near plane
  };
  /// The convex shortcut; false (nothing written) when it does not apply to this pose.
  bool ComputeConvex(const Eigen::Matrix3d& R, const Camera& camera, std::span<VisiblePiece> out,
                     double min_length_px, double near, int* count);
  EdgeKind Classify(const EdgeData& e, const Eigen::Matrix3d& R, const Eigen::Vector3d& A,
                    const Eigen::Vector3d& B) const;

  std::vector<Eigen::Vector3d> vertices_;
  std::vector<EdgeData> edges_;
  std::vector<TriData> tris_;
  double depth_tol_m_ = 0;
  std::size_t max_pieces_ = 0;
  bool convex_ = false;
  std::vector<Eigen::Vector3d> face_normals_;  ///< convex models: outward unit normals
  std::vector<std::uint32_t> face_vertices_;   ///< convex models: one vertex of each face
  std::vector<std::uint8_t> face_front_;       ///< scratch: the face faces the camera
  // Scratch, sized once.
  std::vector<Eigen::Vector3d> cam_vertices_;
  std::vector<TriScratch> tri_scratch_;
  std::vector<std::array<double, 2>> intervals_;
};

}  // namespace tribors
