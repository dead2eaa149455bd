#include "tools/cli/search_options.hpp"

#include <CLI/CLI.hpp>
#include <string>

#include "tools/render/view_options.hpp"

namespace tribors::tools {

void AddSearchOptions(CLI::App* cmd, SearchArgs* a) {
  cmd->add_option("--budget-ms", a->budget_ms, "time budget per image [ms] (0 = none)");
  cmd->add_option("--max-hypotheses", a->max_hypotheses, "hypotheses verified per image at most");
  cmd->add_option("--stall-hypotheses", a->stall_hypotheses,
                  "once a pose is accepted, end the search after this many hypotheses without a "
                  "better one (0 = off)");
  cmd->add_option("--batch-triplets", a->batch_triplets,
                  "model triplets per view class per search batch (fewer: faster, the first "
                  "hypotheses less well ranked)");
  cmd->add_option("--search-segments", a->search_segments,
                  "the longest segments the triplet search indexes (fewer: faster, small or "
                  "broken parts found less often)");
  cmd->add_option("--start-tilts", a->start_tilts,
                  "rings of 8 tilted views around each view class's centre a hypothesis may "
                  "start from (0 = the class centre alone)");
  cmd->add_option("--region", a->region,
                  "X,Y,W,H: search only this rectangle of the frame [px] (the object must lie "
                  "inside it; default: the whole frame)");
}

namespace {

/// --region X,Y,W,H as four integers (x, y >= 0; w, h >= SearchRegion::kMinSide).
SearchRegion ParseRegion(const std::string& text) {
  SearchRegion r;
  int* v[4] = {&r.x, &r.y, &r.width, &r.height};
  std::size_t at = 0;
  for (int i = 0; i < 4; ++i) {
    const std::size_t end = i < 3 ? text.find(',', at) : text.size();
    const std::string part = end == std::string::npos ? "" : text.substr(at, end - at);
    const bool digits = !part.empty() && part.size() <= 5 &&
                        part.find_first_not_of("0123456789") == std::string::npos;
    const int min = i < 2 ? 0 : SearchRegion::kMinSide;
    if (!digits || std::stoi(part) < min)
      BadOption("--region", text,
                "X,Y,W,H in pixels (four integers, x and y >= 0, width and height >= " +
                    std::to_string(SearchRegion::kMinSide) + ", e.g. 100,80,400,300)");
    *v[i] = std::stoi(part);
    at = end + 1;
  }
  return r;
}

}  // namespace

void CheckSearchArgs(const SearchArgs& a) {
  // The recognizer's own ranges (RecognizerLimits::IsValid): beyond them it refused and the
  // message blamed the model file (exit 3); inf passed as a budget.
  if (!(a.budget_ms >= 0 && a.budget_ms <= 1e6))
    BadOption("--budget-ms", a.budget_ms, "a time in 0..1000000 ms (0 = none)");
  if (a.max_hypotheses < 1 || a.max_hypotheses > 100000)
    BadOption("--max-hypotheses", a.max_hypotheses, "a count in 1..100000");
  if (a.stall_hypotheses < 0 || a.stall_hypotheses > 100000)
    BadOption("--stall-hypotheses", a.stall_hypotheses, "a count in 0..100000 (0 = off)");
  if (a.batch_triplets < 1 || a.batch_triplets > 1000)
    BadOption("--batch-triplets", a.batch_triplets, "a count in 1..1000");
  if (a.search_segments < 3 || a.search_segments > 1024)
    BadOption("--search-segments", a.search_segments, "a count in 3..1024");
  if (a.start_tilts < 0 || a.start_tilts > RecognizerOptions::kMaxStartTiltRings)
    BadOption("--start-tilts", a.start_tilts,
              "a count in 0.." + std::to_string(RecognizerOptions::kMaxStartTiltRings));
  if (!a.region.empty()) ParseRegion(a.region);
}

RecognizerLimits WithSearchArgs(RecognizerLimits limits, const SearchArgs& a) {
  limits.time_budget_ms = a.budget_ms;
  limits.max_hypotheses = a.max_hypotheses;
  limits.stall_hypotheses = a.stall_hypotheses;
  limits.batch_triplets = a.batch_triplets;
  limits.search_segments = a.search_segments;
  return limits;
}

RecognizerOptions WithSearchArgs(RecognizerOptions options, const SearchArgs& a,
                                 const Camera& camera) {
  options.start_tilt_rings = a.start_tilts;
  if (a.region.empty()) return options;
  options.region = ParseRegion(a.region);
  std::string why;
  if (!options.region.IsValid(camera.width(), camera.height(), &why))
    BadOption("--region", a.region,
              "a rectangle inside the calibration's " + std::to_string(camera.width()) + "x" +
                  std::to_string(camera.height()) + " frame");
  return options;
}

}  // namespace tribors::tools
