#pragma once
/// CAD import: ViSP .cao wireframes and triangle meshes (STL binary/ASCII, OBJ, PLY) -> a
/// Finalize()d core Wireframe in metres.
///
/// Meshes are turned into a wireframe: coincident vertices are welded (tolerance 1e-6 x model
/// diameter), adjacent coplanar triangles (within 1 degree and 1e-5 x diameter of the face plane)
/// merge into one face, and an edge is kept where the dihedral angle between its two triangles
/// exceeds `crease_angle_deg`, where it bounds the mesh (one triangle) or where more than two
/// triangles meet. .cao files keep their own points, lines and faces (faces may be non-convex;
/// faces out of plane by up to kCaoPlanarityRel x diameter are accepted, as hand-written models
/// often are).
///
/// Every problem with the input is an InputError `file:line: what is wrong` (binary files name
/// the byte offset instead of a line); nothing is allocated from a count before it has been
/// checked against the file size.

#include <string>
#include <vector>

#include "core/wireframe/wireframe.hpp"

namespace tribors::tools {

struct CadOptions {
  double scale = 1.0;              ///< multiplies all coordinates (0.001 for models in mm)
  double crease_angle_deg = 20.0;  ///< meshes: keep edges whose dihedral angle exceeds this

  /// False and a reason naming the option when a value is unusable.
  [[nodiscard]] bool IsValid(std::string* error) const;
};

/// .cao faces may deviate from their plane by this fraction of the model diameter.
constexpr double kCaoPlanarityRel = 0.01;

/// Loads `path`, dispatching on the extension (.cao, .stl, .obj, .ply; case-insensitive).
/// Wireframe::name is the file stem. `notes`, when given, receives one line per thing that was
/// read but not used or repaired (ViSP cylinders/circles, welded or dropped triangles,
/// unreferenced points, ...), each as `file:line: note`. Throws InputError.
Wireframe LoadCad(const std::string& path, const CadOptions& options = {},
                  std::vector<std::string>* notes = nullptr);

}  // namespace tribors::tools
