#pragma once
/// The recognizer's search limits as command-line options, shared by `tribors detect` and
/// `tribors eval`: registration, the range checks (BadOption: one line, exit 2) and the copy
/// into RecognizerLimits.

#include <string>

#include "core/recognizer.hpp"

namespace CLI {
class App;
}  // namespace CLI

namespace tribors::tools {

struct SearchArgs {
  double budget_ms = RecognizerLimits{}.time_budget_ms;
  int max_hypotheses = RecognizerLimits{}.max_hypotheses;
  int stall_hypotheses = RecognizerLimits{}.stall_hypotheses;
  int batch_triplets = RecognizerLimits{}.batch_triplets;
  int search_segments = RecognizerLimits{}.search_segments;
  std::string region;  ///< --region X,Y,W,H; empty = the whole frame
  int start_tilts = RecognizerOptions{}.start_tilt_rings;
};

/// --budget-ms, --max-hypotheses, --stall-hypotheses, --batch-triplets, --search-segments,
/// --region, --start-tilts.
void AddSearchOptions(CLI::App* cmd, SearchArgs* a);

/// Throws (BadOption) for a value out of range, before any file is read.
void CheckSearchArgs(const SearchArgs& a);

/// The limits with the five values set (the others left as given).
RecognizerLimits WithSearchArgs(RecognizerLimits limits, const SearchArgs& a);

/// The options with --region and --start-tilts set, --region checked against the calibration's
/// frame (BadOption).
RecognizerOptions WithSearchArgs(RecognizerOptions options, const SearchArgs& a,
                                 const Camera& camera);

}  // namespace tribors::tools
