#pragma once
/// The probability model of one view class from observations (METHOD.md, "Probability model" and
/// "Pruning"). Used by `tribors train` (observations from renders) and by `tribors refine`
/// (observations from real frames): one definition of p_T, of the statistics and of pruning.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/triplet/triplet.hpp"

namespace tribors::tools {

/// What one training image showed: every extracted segment, and which of them were matched to
/// which model edge (one-to-one).
struct ImageObservations {
  std::vector<Line2> segments;  ///< all extracted segments of the image [px]
  struct Match {
    std::uint32_t edge = 0;     ///< model edge id
    std::uint32_t segment = 0;  ///< index into `segments`
  };
  std::vector<Match> matches;
};

struct StatisticsOptions {
  double min_p_t = 0.5;  ///< discard triplets whose three lines are seen together less often
  int min_images = 3;    ///< a class needs this many images for statistics
  /// Floors of sigma (distance parameters, then orientations [rad]) so that identical renders
  /// cannot produce a zero spread.
  double sigma_floor_distance = 0.02;
  double sigma_floor_orientation = 0.01;  ///< ~0.6 degree
  /// Unreliable triplets: an orientation sigma above this [rad] or a distance sigma above
  /// `max_sigma_distance` removes the triplet.
  double max_sigma_orientation = 0.35;  ///< ~20 degrees
  double max_sigma_distance = 0.6;
  /// Distinctiveness pruning: keep at most this many triplets per class, best rank first.
  int max_triplets = 150;
  /// Triplets whose true match is beaten by more than this many false image triplets on
  /// average are removed (they resemble random triplets).
  double max_distinctiveness = 200.0;
  CostOptions cost;
  int max_segments = 512;  ///< segments per image considered for distinctiveness
};

struct TrainedTriplet {
  std::array<std::uint32_t, 3> edges{};  ///< model edge ids in the kept ordering (base first)
  TripletStats stats;
  double p_t = 0;              ///< share of images in which all three lines were detected
  double distinctiveness = 0;  ///< mean number of false image triplets cheaper than the true one
  std::uint32_t rank = 0;      ///< 0 = best
};

struct ClassStatistics {
  std::vector<TrainedTriplet> triplets;  ///< sorted by rank
  std::vector<double> edge_rates;        ///< detection rate per model edge id
  int images = 0;
  /// Counters of the pruning steps, for reports.
  int candidates = 0, kept_after_p_t = 0, kept_after_sigma = 0, kept_after_distinctiveness = 0;
};

/// Mean and standard deviation of one parameter over observations, honouring its period
/// (circular mean for angles).
void ParameterStatistics(int param, std::span<const double> values, double* mean, double* sigma);

/// Sorts triplets best first (by p_T / (1 + distinctiveness), ties by edge ids), keeps at most
/// `max_triplets` and numbers their ranks: the last step of BuildClassStatistics.
void RankTriplets(std::vector<TrainedTriplet>* triplets, int max_triplets);

/// The full pipeline for one view class with `num_edges` model edges.
ClassStatistics BuildClassStatistics(std::span<const ImageObservations> images, int num_edges,
                                     const StatisticsOptions& options);

}  // namespace tribors::tools
