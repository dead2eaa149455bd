// `tribors refine`: a real probability model from feature logs of verified real frames
// (METHOD.md, "Real probability models").
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "core/model/model_view.hpp"
#include "tools/cli/commands.hpp"
#include "tools/cli/result_json.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/loaded_file.hpp"
#include "tools/refine/feature_log.hpp"
#include "tools/refine/refine.hpp"
#include "tools/render/view_options.hpp"
#include "tools/train/model_builder.hpp"

namespace tribors::tools {
namespace {

struct RefineArgs {
  std::string model, out;
  std::vector<std::string> logs;
  double blend = RefineOptions{}.blend;
  int min_frames = RefineOptions{}.min_frames_per_class;
  bool nearest_class = false;
  bool json = false;
};

void RunRefine(const RefineArgs& a) {
  if (!(a.blend >= 0 && a.blend <= 1) || !std::isfinite(a.blend))
    BadOption("--blend", a.blend, "a weight in [0, 1] (0 = real statistics only, 1 = synthetic)");
  if (a.min_frames < 1 || a.min_frames > 1000000)
    BadOption("--min-frames", a.min_frames, "a frame count in 1..1000000");
  if (a.out == a.model || SameFile(a.out, a.model))
    BadOption("-o", a.out, "a file other than the --model it refines");
  if (const std::string* log = SameFileAsAny(a.out, a.logs))
    BadOption("-o", a.out, "a file other than the feature log " + *log);
  if (const std::string why = OutputFileProblem(a.out); !why.empty())
    BadOption("-o", a.out, "a model file to write (" + why + ")");
  if (const std::string* log = RepeatedFile(a.logs))
    BadOption("--features", *log, "each log once (its frames would count twice)");

  const LoadedFile file(a.model);
  model::ModelView view;
  std::string error;
  if (!view.Open(file.bytes(), &error)) throw InputError(Where(a.model, 0, error));

  // The same log under two names (a copy) counted its frames twice, as a log given twice did.
  std::vector<std::pair<std::uint32_t, std::uint64_t>> hashes;
  for (std::size_t i = 0; i < a.logs.size(); ++i) {
    std::pair<std::uint32_t, std::uint64_t> h;
    HashFile(a.logs[i], &h.first, &h.second);
    for (std::size_t j = 0; j < i; ++j)
      if (hashes[j] == h)
        BadOption("--features", a.logs[i],
                  "each log once: it holds the same bytes as " + a.logs[j] +
                      " (its frames would count twice)");
    hashes.push_back(h);
  }

  std::vector<FeatureLog> logs;
  std::vector<std::string> notes;
  for (const std::string& path : a.logs)
    logs.push_back(LoadFeatureLog(path, true, &notes));
  // One image in two logs (detect --features run twice over it) counted 2 frames.
  DropRepeatedFrames(&logs, a.logs, &notes);
  for (const std::string& n : notes)
    std::fprintf(stderr, "tribors: note: %s\n", n.c_str());

  // Logs without a frame (detect on images that all failed) refine nothing: no model is
  // written (one identical to the input was, with exit 0).
  std::size_t frames = 0;
  for (const FeatureLog& log : logs)
    frames += log.frames.size();
  if (frames == 0)
    throw std::runtime_error(
        "the feature logs hold no frame (detect logs one per match): "
        "nothing to refine, no model written");
  RefineOptions o;
  o.blend = a.blend;
  o.min_frames_per_class = a.min_frames;
  o.nearest_class = a.nearest_class;
  o.command_line = CommandLine();
  RefineReport r;
  const model::ModelData data = RefineModel(view, logs, a.logs, a.model, o, &r);
  WriteModelFile(a.out, data);
  for (const std::string& n : r.notes)
    std::fprintf(stderr, "tribors: note: %s\n", n.c_str());

  if (a.json) {
    const nlohmann::json out{{"model", a.model},
                             {"output", a.out},
                             {"logs", a.logs},
                             {"frames", r.frames},
                             {"frames_per_class", r.frames_per_class},
                             {"frames_reassigned", r.frames_reassigned},
                             {"blend", a.blend},
                             {"min_frames", a.min_frames},
                             {"classes_refined", r.classes_refined},
                             {"classes_kept", r.classes_kept},
                             {"triplets_before", r.triplets_before},
                             {"triplets_after", r.triplets_after},
                             {"notes", r.notes}};
    std::printf("%s\n", JsonLine(out).c_str());
    return;
  }
  std::printf(
      "refined %s with %d frames from %zu log%s: %d view class%s refined, %d kept synthetic "
      "(fewer than %d frames), blend %.2f, %d -> %d triplets -> %s\n",
      a.model.c_str(), r.frames, a.logs.size(), a.logs.size() == 1 ? "" : "s", r.classes_refined,
      r.classes_refined == 1 ? "" : "es", r.classes_kept, a.min_frames, a.blend, r.triplets_before,
      r.triplets_after, a.out.c_str());
  std::printf("  frames per class:");
  for (int n : r.frames_per_class)
    std::printf(" %d", n);
  std::printf("\n  %d frame%s moved to the class nearest the pose (modulo symmetry)\n",
              r.frames_reassigned, r.frames_reassigned == 1 ? "" : "s");
}

}  // namespace

void AddRefineCommand(CLI::App& app) {
  auto a = std::make_shared<RefineArgs>();
  CLI::App* cmd = app.add_subcommand(
      "refine", "Rebuild a model's triplet statistics from feature logs of real frames");
  cmd->add_option("--model", a->model, "the synthetic model the logs were made with (.trbm)")
      ->required();
  cmd->add_option("--features", a->logs, "feature logs (.trfl) of verified frames")
      ->required()
      ->expected(1, -1);
  cmd->add_option("-o,--output", a->out, "refined model file to write (.trbm)")->required();
  cmd->add_option("--blend", a->blend,
                  "weight of the synthetic statistics, 0..1 (0 = real only, the default)");
  cmd->add_option("--min-frames", a->min_frames,
                  "real frames a view class needs; fewer keep the synthetic model");
  cmd->add_flag("--nearest-class", a->nearest_class,
                "put each frame into the view class nearest its pose, modulo the object's "
                "symmetry (default: the class it was matched with)");
  cmd->add_flag("--json", a->json, "one JSON object");
  cmd->callback([a]() { RunRefine(*a); });
}

}  // namespace tribors::tools
