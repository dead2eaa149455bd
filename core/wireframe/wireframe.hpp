#pragma once
/// The 3D model: vertices, edges and planar faces. Built offline (CAD import, model file) and
/// immutable afterwards; the run-time structures (Visibility) are derived from it once.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace tribors {

constexpr std::int32_t kNoFace = -1;

/// A model edge between two vertices. Up to two adjacent faces are recorded; an edge shared by
/// more than two faces is non-manifold (`extra_faces` > 0) and keeps its first two.
struct WireEdge {
  std::uint32_t a = 0, b = 0;       ///< vertex indices, a != b
  std::int32_t face0 = kNoFace;     ///< first adjacent face or kNoFace
  std::int32_t face1 = kNoFace;     ///< second adjacent face or kNoFace
  std::uint32_t extra_faces = 0;    ///< adjacent faces beyond two (non-manifold)
  std::string name;                 ///< optional (ViSP .cao `name=`)
};

/// A planar polygon over vertex indices (3 or more, no repeats). Orientation is not relied on.
struct WireFace {
  std::vector<std::uint32_t> vertices;
  std::string name;  ///< optional (ViSP .cao `name=`)
};

/// One triangle of a face's triangulation.
struct WireTriangle {
  std::array<std::uint32_t, 3> v{};
  std::uint32_t face = 0;  ///< index into Wireframe::faces
};

struct Wireframe {
  std::string name;
  std::vector<Eigen::Vector3d> vertices;  ///< [metres] in the model frame
  std::vector<WireEdge> edges;
  std::vector<WireFace> faces;
  std::vector<WireTriangle> triangles;    ///< filled by Finalize()

  /// Adds every face boundary edge not yet present (an edge is the unordered vertex pair),
  /// fills face adjacency of all edges, and triangulates every face (ear clipping in the face
  /// plane, so non-convex faces are handled). Call once after vertices/edges/faces are set.
  /// Returns false and a reason naming the face/edge/vertex when the model is inconsistent
  /// (index out of range, degenerate or non-planar face beyond `planarity_tol` [m], zero-length
  /// edge, non-finite vertex).
  bool Finalize(std::string* error, double planarity_tol = 1e-4);

  /// Unit normal of face f from Newell's method (orientation follows the vertex order).
  [[nodiscard]] Eigen::Vector3d FaceNormal(std::size_t f) const;
  /// Axis-aligned bounds of the vertices.
  [[nodiscard]] Eigen::Vector3d BoundsMin() const;
  [[nodiscard]] Eigen::Vector3d BoundsMax() const;
  /// Largest extent of the bounding box diagonal [m].
  [[nodiscard]] double Diameter() const;
};

}  // namespace tribors
