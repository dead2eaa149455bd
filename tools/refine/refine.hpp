#pragma once
/// `tribors refine`: a real probability model from feature logs of verified real frames
/// (METHOD.md, "Real probability models"). The same statistics and pruning as training
/// (tools/train/statistics.hpp, shared code), per view class, from the real observations; a
/// class without enough real frames keeps its synthetic model; `blend` mixes in the synthetic
/// statistics for triplets seen too rarely in the real data.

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
};

struct RefineReport {
  int frames = 0;                     ///< logged frames used
  int classes_refined = 0;            ///< classes with a real model
  int classes_kept = 0;               ///< classes that kept the synthetic model
  std::vector<int> frames_per_class;  ///< over all classes of all objects, in model order
  int triplets_before = 0, triplets_after = 0;
};

/// Builds the refined model. `synthetic` is the model the logs were made with (its CRC must
/// match the logs'; checked by the caller with the file CRC). Provenance (source model, logs,
/// frame counts, blend) goes into the metadata.
model::ModelData RefineModel(const model::ModelView& synthetic, const std::vector<FeatureLog>& logs,
                             const std::vector<std::string>& log_paths,
                             const std::string& synthetic_path, const RefineOptions& options,
                             RefineReport* report);

}  // namespace tribors::tools
