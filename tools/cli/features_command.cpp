// `tribors features info`: what feature logs (.trfl, from `tribors detect --features`) hold.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "tools/cli/commands.hpp"
#include "tools/cli/result_json.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/refine/feature_log.hpp"
#include "tools/render/view_options.hpp"

namespace tribors::tools {
namespace {

struct FeaturesInfoArgs {
  std::vector<std::string> logs;
  bool json = false;
  bool strict = false;
};

void RunFeaturesInfo(const FeaturesInfoArgs& a) {
  if (const std::string* again = RepeatedFile(a.logs))  // its frames were counted twice
    BadOption("LOG", *again, "each log once (it is given twice)");
  std::vector<std::string> notes;
  std::vector<FeatureLog> logs = LoadFeatureLogs(a.logs, !a.strict, &notes);
  DropRepeatedFrames(&logs, a.logs, &notes);
  for (const std::string& n : notes)
    std::fprintf(stderr, "tribors: note: %s\n", n.c_str());

  const FeatureLogInfo& info = logs.front().info;
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> per_class;  // (object, class) -> frames
  std::size_t frames = 0, segments = 0, matches = 0;
  nlohmann::json files = nlohmann::json::array();
  for (std::size_t i = 0; i < logs.size(); ++i) {
    files.push_back({{"path", a.logs[i]}, {"frames", logs[i].frames.size()}});
    for (const FeatureFrame& f : logs[i].frames) {
      ++per_class[{f.object, f.view_class}];
      segments += f.segments.size();
      matches += f.matches.size();
    }
    frames += logs[i].frames.size();
  }
  const double mean_segments = frames > 0 ? static_cast<double>(segments) / frames : 0.0;
  const double mean_matches = frames > 0 ? static_cast<double>(matches) / frames : 0.0;

  if (a.json) {
    nlohmann::json classes = nlohmann::json::array();
    for (const auto& [key, n] : per_class)
      classes.push_back({{"object", key.first}, {"view_class", key.second}, {"frames", n}});
    const nlohmann::json out{
        {"logs", files},
        {"model",
         {{"name", info.model_name}, {"crc32", info.model_crc}, {"bytes", info.model_bytes}}},
        {"image", {{"width", info.image_width}, {"height", info.image_height}}},
        {"frames", frames},
        {"view_classes", classes},
        {"mean_segments", std::round(mean_segments * 100) / 100},
        {"mean_matches", std::round(mean_matches * 100) / 100},
        {"notes", notes}};
    std::printf("%s\n", JsonLine(out).c_str());
    return;
  }
  std::printf("model:    %s (CRC-32 0x%08x, %llu bytes), images %dx%d\n", info.model_name.c_str(),
              info.model_crc, static_cast<unsigned long long>(info.model_bytes), info.image_width,
              info.image_height);
  for (std::size_t i = 0; i < logs.size(); ++i)
    std::printf("log:      %s: %zu frames\n", a.logs[i].c_str(), logs[i].frames.size());
  std::printf("frames:   %zu, mean %.1f segments and %.1f matches per frame\n", frames,
              mean_segments, mean_matches);
  for (const auto& [key, n] : per_class)
    std::printf("  object %u class %3u: %d frames\n", key.first, key.second, n);
}

}  // namespace

void AddFeaturesCommand(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand("features", "Inspect feature logs (.trfl)");
  cmd->require_subcommand(1);
  auto a = std::make_shared<FeaturesInfoArgs>();
  CLI::App* info = cmd->add_subcommand(
      "info", "Frames, view classes, model and mean segments/matches of feature logs");
  info->add_option("logs", a->logs, "feature logs (.trfl) made with the same model")->required();
  info->add_flag("--json", a->json, "one JSON object");
  info->add_flag("--strict", a->strict, "a cut-off last record is an error, not a note");
  info->callback([a]() { RunFeaturesInfo(*a); });
}

}  // namespace tribors::tools
