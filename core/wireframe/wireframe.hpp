#pragma once
/// The 3D model: vertices, edges and planar faces. Built offline (CAD import, model file) and
/// immutable afterwards; the run-time structures (Visibility) are derived from it once.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace tribors {

constexpr std::int32_t kNoFace = -1;

/// A model edge between two vertices. Up to two adjacent faces are recorded; an edge shared by
/// more than two faces is non-manifold (`extra_faces` > 0) and keeps its first two.
struct WireEdge {
  std::uint32_t a = 0, b = 0;     ///< vertex indices, a != b
  std::int32_t face0 = kNoFace;   ///< first adjacent face or kNoFace
  std::int32_t face1 = kNoFace;   ///< second adjacent face or kNoFace
  std::uint32_t extra_faces = 0;  ///< adjacent faces beyond two (non-manifold)
  std::string name;               ///< optional (ViSP .cao `name=`)
};

/// A planar face. Either a simple polygon over vertex indices (3 or more, no repeats, any
/// winding; orientation is not relied on), or -- for mesh importers -- a planar set of triangles.
struct WireFace {
  /// Polygon faces: the boundary loop in order. Triangle-set faces: the vertices the triangles
  /// use, in any order (informative only; Finalize() fills it when left empty).
  std::vector<std::uint32_t> vertices;
  std::string name;  ///< optional (ViSP .cao `name=`)
  /// Optional triangulation supplied by the importer (e.g. coplanar mesh triangles merged into
  /// one face, possibly with holes). When non-empty, Finalize() uses these triangles instead of
  /// ear clipping `vertices`, and the face boundary is the set of triangle sides used by exactly
  /// one triangle of the face.
  std::vector<std::array<std::uint32_t, 3>> triangles;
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
  std::vector<WireTriangle> triangles;  ///< filled by Finalize()
  /// When true (the default) Finalize() adds every face boundary side that is not yet an edge.
  /// Mesh importers that choose the edges themselves (dihedral angle above a crease threshold)
  /// set it to false, so that e.g. a slight bend between two faces does not become an edge.
  bool add_boundary_edges = true;

  /// Adds every face boundary edge not yet present (an edge is the unordered vertex pair),
  /// fills face adjacency of all edges, and triangulates every face (ear clipping in the face
  /// plane, so non-convex faces are handled). Call once after vertices/edges/faces are set.
  /// Returns false and a reason naming the face/edge/vertex when the model is inconsistent
  /// (index out of range, degenerate or non-planar face beyond `planarity_tol` [m], zero-length
  /// edge, non-finite vertex).
  /// Details: duplicate edges (the same unordered vertex pair twice) are merged into the first
  /// (which takes the later name if it had none); an edge is adjacent to a face when it is one of
  /// the face's boundary sides; polygon vertices lying on a straight side (collinear) produce no
  /// zero-area triangle; a triangle-set face with an empty `vertices` gets its used vertices.
  /// Calling it again recomputes adjacency and triangles (idempotent).
  bool Finalize(std::string* error, double planarity_tol = 1e-4);

  /// Unit normal of face f from Newell's method (orientation follows the vertex order); for a
  /// triangle-set face the normalized sum of its triangles' normals. Zero for a degenerate face.
  [[nodiscard]] Eigen::Vector3d FaceNormal(std::size_t f) const;
  /// Axis-aligned bounds of the vertices.
  [[nodiscard]] Eigen::Vector3d BoundsMin() const;
  [[nodiscard]] Eigen::Vector3d BoundsMax() const;
  /// Largest extent of the bounding box diagonal [m].
  [[nodiscard]] double Diameter() const;
};

/// Ear-clipping triangulation of one simple planar polygon (3D points in loop order, either
/// winding, non-convex allowed). Appends triangles as indices into `polygon`, wound like the
/// polygon, to `out`; vertices on a straight side yield no zero-area triangle. Returns false
/// when the polygon is degenerate (fewer than 3 points, zero area, non-finite). A self-crossing
/// polygon still gets a triangulation (the best available ear is clipped when none is clean).
bool TriangulatePolygon(std::span<const Eigen::Vector3d> polygon,
                        std::vector<std::array<std::uint32_t, 3>>* out);

}  // namespace tribors
