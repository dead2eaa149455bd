#pragma once
/// `tribors refine`: a real probability model from feature logs of verified real frames
/// (METHOD.md, "Real probability models"). The same statistics and pruning as training
/// (tools/train/statistics.hpp, shared code), per view class, from the real observations; a
/// class without enough real frames keeps its synthetic model; `blend` mixes in the synthetic
/// statistics for triplets seen too rarely in the real data.
///
/// Per class with enough frames, the real statistics replace the class's triplets and per-edge
/// detection rates (blend 0), or are mixed with the synthetic ones (0 < blend < 1): a triplet of
/// both models (the same three edges) gets blend * synthetic + (1 - blend) * real of p_T, the
/// means (wrapped for angles), sigmas, absolute means and distinctiveness when both keep the
/// same ordering; with different orderings (base lines) the parameters of the side with the
/// larger weight are taken and only p_T is mixed. A triplet of the real model alone gets p_T
/// scaled by 1 - blend. The class is then ranked again as training ranks (RankTriplets) and
/// capped at statistics.max_triplets. Everything else (geometry, camera, view classes and their
/// verifier thresholds, view members) is copied unchanged. A class whose real statistics keep no
/// triplet keeps its synthetic model (with a note in the report).

#include <string>
#include <vector>

#include "core/model/model_view.hpp"
#include "core/model/model_writer.hpp"
#include "tools/refine/feature_log.hpp"
#include "tools/train/statistics.hpp"

namespace tribors::tools {

struct RefineOptions {
  /// Weight of the synthetic statistics in [0, 1]: 0 = the real statistics alone (where a class
  /// has real frames), 1 = the synthetic model unchanged. Between: per triplet present in both,
  /// mean/sigma/p_t interpolated; triplets only in the synthetic model are kept with their
  /// p_t scaled by `blend`.
  double blend = 0.0;
  int min_frames_per_class = 3;  ///< fewer real frames: the class keeps its synthetic model
  StatisticsOptions statistics;  ///< the same defaults as training
  /// Segments per frame that feed the statistics: the longest, as training keeps them
  /// (TrainOptions::max_image_segments); matches to shorter segments are dropped. 0 = the
  /// synthetic model's training value (metadata "max_image_segments"), else training's default.
  int max_image_segments = 0;
  /// true: put each frame into the view class whose centre is nearest its pose modulo the
  /// object's symmetry (edge ids relabelled), keeping the logged class when it is within 1
  /// degree of the nearest: the classes `tribors eval --triplet-rates` grades a frame by. false
  /// (default): the class each frame was matched with (for a symmetric object often a symmetric
  /// copy of the class nearest its view; over a class's whole region the nearest centre is not
  /// always the class that training's clustering gave the view to).
  bool nearest_class = false;
  std::string command_line;  ///< recorded in the metadata
};

struct RefineReport {
  int frames = 0;                     ///< logged frames used
  int classes_refined = 0;            ///< classes with a real model
  int classes_kept = 0;               ///< classes that kept the synthetic model
  std::vector<int> frames_per_class;  ///< over all classes of all objects, in model order
  /// Frames put into another class than the one they were matched with: the class nearest their
  /// pose modulo the object's symmetry (their edge ids relabelled accordingly).
  int frames_reassigned = 0;
  int triplets_before = 0, triplets_after = 0;
  std::vector<std::string> notes;  ///< one line each (classes whose real statistics were empty)
};

/// Builds the refined model. `synthetic` is the model the logs were made with: the CRC-32 of its
/// bytes (the whole file, as HashFile computes it) must equal every log's model_crc. Provenance
/// (source model, logs, frame counts, blend) goes into the metadata under "refined".
/// Throws InputError naming the log (`log_paths[i]`, or "log i") for a CRC or image size that
/// does not fit the model, and the log and record for an object, view class, edge or segment
/// index out of range.
model::ModelData RefineModel(const model::ModelView& synthetic, const std::vector<FeatureLog>& logs,
                             const std::vector<std::string>& log_paths,
                             const std::string& synthetic_path, const RefineOptions& options,
                             RefineReport* report);

}  // namespace tribors::tools
