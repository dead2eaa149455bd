#pragma once
/// Hidden-line removal of a Wireframe for a pose and camera, allocation-free after construction.
///
/// An edge piece is hidden where it lies behind any triangle of the model's own faces (faces the
/// edge belongs to excluded), so self-occlusion of non-convex parts is handled. Each visible piece
/// is reported with its parameter range along the 3D edge and its projection; an edge is a
/// silhouette when its adjacent faces project to the same side of it (or it has only one), an
/// interior crease when they project to opposite sides, and `flat` when its two faces are
/// coplanar (no visible edge in a real image).

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "core/wireframe/wireframe.hpp"

namespace tribors {

enum class EdgeKind : std::uint8_t { kSilhouette, kCrease, kFlat, kWire /* no faces */ };

struct VisiblePiece {
  std::uint32_t edge = 0;        ///< index into Wireframe::edges
  double s0 = 0, s1 = 1;         ///< visible range along the edge, 0 = vertex a, 1 = vertex b
  Eigen::Vector2d p0, p1;        ///< [px] Camera::Project of the piece's 3D end points
  EdgeKind kind = EdgeKind::kWire;
};

class Visibility {
 public:
  /// Copies what it needs from `model` into flat arrays; all memory is allocated here.
  explicit Visibility(const Wireframe& model);

  /// Visible pieces of all edges for `camera_from_model`. Edge parts behind the camera's near
  /// plane (z < near_m) are clipped. Pieces shorter than `min_length_px` are dropped. Writes at
  /// most out.size() pieces; returns the number written, or -1 when `out` was too small (the
  /// first out.size() pieces are still valid). Allocates nothing.
  int Compute(const Pose& camera_from_model, const Camera& camera, std::span<VisiblePiece> out,
              double min_length_px = 0.5, double near_m = 1e-3);

  /// Upper bound on the number of pieces Compute() can produce (size `out` with it).
  [[nodiscard]] std::size_t MaxPieces() const;

 private:
  // Implementation-defined flat storage; sized in the constructor.
  struct Impl;
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<WireEdge> edges_;
  std::vector<std::array<std::uint32_t, 3>> tri_vertices_;
  std::vector<std::uint32_t> tri_face_;
  std::vector<Eigen::Vector3d> face_normals_;
  std::vector<double> face_offsets_;
  // Scratch, sized once.
  std::vector<Eigen::Vector3d> cam_vertices_;
  std::vector<std::array<double, 2>> intervals_;
  std::size_t max_pieces_ = 0;
};

}  // namespace tribors
