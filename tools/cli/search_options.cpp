#include "tools/cli/search_options.hpp"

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
}

void CheckSearchArgs(const SearchArgs& a) {
  if (!(a.budget_ms >= 0))
    BadOption("--budget-ms", std::to_string(a.budget_ms), "a time >= 0 ms (0 = none)");
  if (a.max_hypotheses < 1)
    BadOption("--max-hypotheses", std::to_string(a.max_hypotheses), "a count >= 1");
  if (a.stall_hypotheses < 0 || a.stall_hypotheses > 100000)
    BadOption("--stall-hypotheses", std::to_string(a.stall_hypotheses),
              "a count in 0..100000 (0 = off)");
  if (a.batch_triplets < 1 || a.batch_triplets > 1000)
    BadOption("--batch-triplets", std::to_string(a.batch_triplets), "a count in 1..1000");
  if (a.search_segments < 3 || a.search_segments > 1024)
    BadOption("--search-segments", std::to_string(a.search_segments), "a count in 3..1024");
}

RecognizerLimits WithSearchArgs(RecognizerLimits limits, const SearchArgs& a) {
  limits.time_budget_ms = a.budget_ms;
  limits.max_hypotheses = a.max_hypotheses;
  limits.stall_hypotheses = a.stall_hypotheses;
  limits.batch_triplets = a.batch_triplets;
  limits.search_segments = a.search_segments;
  return limits;
}

}  // namespace tribors::tools
