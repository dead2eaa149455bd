#pragma once
/// Near-symmetries of a wireframe: rigid motions that lay most, but not all, of its edges onto its
/// own edges. A part whose bulk is symmetric and whose asymmetric detail is small or faint (the
/// chateau's box-shaped tower on its flat floor plate) shows nearly the same edges from the true
/// pose and from the pose turned by such a motion; the recognizer verifies those turned poses
/// of every accepted pose and keeps the one that explains the image best. Exact symmetries (the
/// cube's 24 rotations) map all edges and are left out: their poses are equivalent.

#include <Eigen/Core>
#include <vector>

#include "core/wireframe/wireframe.hpp"

namespace tribors {

struct NearSymmetry {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< x -> R x + t, in the model frame
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      ///< [m]
  double overlap = 0;  ///< share of the edge length the motion lays onto edges
};

struct NearSymmetryOptions {
  double min_overlap = 0.5;   ///< at least this share of the edge length lands on edges
  double max_overlap = 0.98;  ///< at or above: an exact symmetry (equivalent poses), left out
  /// [share of the bounding box diagonal] a moved edge sample within this of an edge lies on it
  double distance_share = 0.02;
  double angle_deg = 5;  ///< and its direction within this of that edge's
  int max_results = 16;  ///< the highest overlaps
  /// Candidate motions scored at most; each costs about 9 x edges^2 tests, and the work is also
  /// held under 2 x 10^8 of them (a model of 300 edges scores its first 246 candidates).
  int max_trials = 5000;
};

/// Candidate motions map a corner (a vertex and two of its edges) onto another corner with the
/// same angle and edge lengths within 10%; each is scored by sampling the moved edges. Sorted by
/// overlap, highest first; motions within angle_deg and twice the distance tolerance of a
/// higher-scoring one are left out (a nearly symmetric part gives each several times).
std::vector<NearSymmetry> FindNearSymmetries(const Wireframe& w, const NearSymmetryOptions& o = {});

}  // namespace tribors
