#pragma once
/// View classes (METHOD.md, "View classes"): viewpoints whose structural descriptions are alike.
///
/// Viewing directions are sampled on a Fibonacci lattice of the requested sphere patch at the
/// middle of the distance range. Roll and distance change neither which edges are visible nor
/// the triplets' invariant parameters, so they do not split classes; they are randomized in the
/// training renders instead. The structural description of a view is the projected visible
/// length of every model edge (hidden lines removed; coplanar "flat" edges and pieces shorter
/// than `min_edge_px` count as invisible). The relational distance of two views is
///   D(a, b) = sum_e |L_e(a) - L_e(b)| / sum_e max(L_e(a), L_e(b))       in [0, 1]
/// (0: the same edges with the same lengths; 1: no edge in common). Views are grouped by
/// average-linkage agglomerative clustering until the closest two groups are further apart than
/// `merge_distance`; groups smaller than `min_members` join their nearest group.
///
/// Symmetric objects (the cube) produce classes that are the same up to a relabelling of edges;
/// they are kept as separate classes: each costs only its triplets, and the count is bounded by
/// the number of views (a cube gives 26 or fewer: faces, edges and corners).

#include <cstdint>
#include <span>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/wireframe/wireframe.hpp"
#include "tools/render/view_sampling.hpp"

namespace tribors::tools {

struct ViewClassOptions {
  int views = 400;              ///< viewing directions sampled on the patch
  double merge_distance = 0.3;  ///< average-linkage threshold on D
  int min_members = 3;          ///< smaller groups join their nearest group
  double min_edge_px = 8;       ///< [px] shorter visible edges do not count
};

struct ViewClass {
  std::vector<int> members;  ///< indices into ViewClasses::views
  int centre = 0;            ///< the medoid member (smallest summed distance to the others)
  double prior = 0;          ///< members / views
  double spread_deg = 0;     ///< [deg] RMS angle between member directions and the centre's
};

struct ViewClasses {
  std::vector<ViewAngles> views;                 ///< roll 0, distance = middle of the range
  std::vector<std::vector<float>> descriptions;  ///< per view: visible length per edge [px]
  std::vector<ViewClass> classes;                ///< largest prior first
  double spacing_deg = 0;                        ///< [deg] mean angular spacing of the views
};

/// D(a, b) above; 0 for two empty descriptions.
double RelationalDistance(std::span<const float> a, std::span<const float> b);

ViewClasses ComputeViewClasses(const Wireframe& model, const Camera& camera, const ViewRange& range,
                               const ViewClassOptions& options);

}  // namespace tribors::tools
