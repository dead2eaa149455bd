// `tribors train` and `tribors model info`: compile a CAD model into a binary model file, and
// describe one.
#include <sys/resource.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/core/utility.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "core/lines/binning.hpp"
#include "core/model/model_view.hpp"
#include "core/util/printable.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/cli/commands.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/json_text.hpp"
#include "tools/common/loaded_file.hpp"
#include "tools/render/view_options.hpp"
#include "tools/train/model_builder.hpp"
#include "tools/train/trainer.hpp"

namespace tribors::tools {
namespace {

struct TrainArgs {
  std::string cad, out, camera, symmetry = "auto";
  ViewRangeArgs range;
  int views = ViewClassOptions{}.views;
  int renders = TrainOptions{}.renders_per_class;
  std::uint64_t seed = 1;
  int threads = 0;
  int binning = 1;
  double scale = 1.0;
  bool quiet = false;
  std::string command_line;
};

/// A cube: 8 vertices, 12 edges of equal length, 6 faces.
bool LooksLikeCube(const Wireframe& w) {
  if (w.vertices.size() != 8 || w.edges.size() != 12 || w.faces.size() != 6) return false;
  const double l0 = (w.vertices[w.edges[0].a] - w.vertices[w.edges[0].b]).norm();
  for (const auto& e : w.edges)
    if (std::abs((w.vertices[e.a] - w.vertices[e.b]).norm() - l0) > 1e-3 * l0) return false;
  return true;
}

double PeakRssMiB() {
  struct rusage ru {};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;  // Linux: KiB
}

void RunTrain(const TrainArgs& a) {
  for (const std::string* in : {&a.cad, &a.camera})
    if (SameFile(a.out, *in)) BadOption("-o", a.out, "a file other than the input " + *in);
  if (const std::string why = OutputFileProblem(a.out); !why.empty())
    BadOption("-o", a.out, "a model file to write (" + why + ")");
  if (a.views < 10 || a.views > 20000) BadOption("--views", a.views, "10..20000 viewpoints");
  if (a.renders < 3 || a.renders > 10000)
    BadOption("--renders", a.renders, "3..10000 renders per view class");
  if (a.threads < 0 || a.threads > 256) BadOption("--threads", a.threads, "0..256 (0 = all cores)");
  if (a.binning < 1 || a.binning > kMaxBinning)
    BadOption("--binning", a.binning,
              "1.." + std::to_string(kMaxBinning) + " (pixels per side of a binned block)");
  if (!(a.scale > 0) || !std::isfinite(a.scale)) BadOption("--scale", a.scale, "a factor > 0");
  if (a.symmetry != "auto" && a.symmetry != "none" && a.symmetry != "cube")
    BadOption("--symmetry", a.symmetry, "auto, none or cube");
  ParseViewAngles(a.range);  // option errors before any file is read

  const Camera calibration = LoadCalibration(a.camera);
  // With --binning k the model is trained for the calibration's frames binned by k, and every
  // recognizer given that calibration bins its frames by k (RecognitionBinning()).
  const Camera camera = a.binning > 1 ? calibration.Binned(a.binning) : calibration;
  if (camera.width() < 64 || camera.height() < 64)
    BadOption("--binning", a.binning,
              "a binning that leaves at least 64 x 64 px of the calibration's " +
                  std::to_string(calibration.width()) + "x" + std::to_string(calibration.height()));
  CadOptions cad;
  cad.scale = a.scale;
  std::vector<std::string> cad_notes;
  const Wireframe model = LoadCad(a.cad, cad, &cad_notes);
  for (const std::string& n : cad_notes)  // what the import dropped or doubts: not silent
    std::fprintf(stderr, "tribors train: note: %s\n", n.c_str());
  if (model.triangles.empty())
    throw InputError(Where(a.cad, 0, "the model has no faces (training renders need faces)"));

  TrainOptions o;
  o.range = ResolveViewRange(a.range, model, camera);
  o.classes.views = a.views;
  o.renders_per_class = a.renders;
  o.seed = a.seed;
  o.threads = a.threads > 0 ? a.threads
                            : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  cv::setNumThreads(0);

  const bool tty = isatty(STDERR_FILENO) && !a.quiet;
  const auto start = std::chrono::steady_clock::now();
  auto progress = [&](int done, int total) {
    if (a.quiet) return;
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double eta = done > 0 ? s * (total - done) / done : 0;
    if (tty) {
      const int width = 30, filled = total > 0 ? width * done / total : width;
      std::fprintf(stderr, "\rtrain [%.*s%*s] %d/%d view classes  %.0fs  ETA %.0fs ", filled,
                   "##############################", width - filled, "", done, total, s, eta);
      if (done == total) std::fprintf(stderr, "\n");
    } else {
      std::fprintf(stderr, "train: view class %d/%d done (%.0fs, ETA %.0fs)\n", done, total, s,
                   eta);
    }
  };
  const TrainResult r = Train(model, camera, o, progress);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  ModelProvenance prov;
  prov.source_path = a.cad;
  HashFile(a.cad, &prov.source_crc32, &prov.source_bytes);
  prov.command_line = a.command_line;
  const std::uint32_t symmetry =
      a.symmetry == "cube" || (a.symmetry == "auto" && LooksLikeCube(model)) ? 1 : 0;
  std::size_t triplets = 0;
  for (const auto& c : r.classes)
    triplets += c.statistics.triplets.size();
  for (const std::string& w : EmptyClassWarnings(r, o.statistics))
    std::fprintf(stderr, "tribors train: warning: %s\n", w.c_str());
  if (r.truncated_renders > 0)
    std::fprintf(stderr,
                 "tribors train: warning: %d of %d renders had more than %d line segments (the "
                 "extractor's capacity); theirs were cut off there\n",
                 r.truncated_renders, r.renders, o.lines.max_segments);
  // A model without triplets opens and runs but can never form a hypothesis: refuse to write it.
  if (triplets == 0) {
    char range[64];
    std::snprintf(range, sizeof range, "%g:%g m", o.range.distance_min_m, o.range.distance_max_m);
    throw std::runtime_error(a.out + ": not written: no view class kept a triplet (warnings " +
                             "above), so the model could recognize nothing; check that the " +
                             "part shows edges at --distance " + range + " through " + a.camera);
  }
  const model::ModelData data = BuildModelData(model, camera, o, r, prov, symmetry);
  WriteModelFile(a.out, data);
  char binned[96] = "";
  if (a.binning > 1)
    std::snprintf(binned, sizeof binned, " for %dx%d frames binned by %d to %dx%d",
                  calibration.width(), calibration.height(), a.binning, camera.width(),
                  camera.height());
  std::printf(
      "trained %s%s: %zu view classes from %d views, %d renders, %zu triplets -> %s "
      "(%.1f s, %d threads, peak RSS %.0f MiB)\n",
      model.name.c_str(), binned, r.classes.size(), r.views, r.renders, triplets, a.out.c_str(),
      seconds, o.threads, PeakRssMiB());
}

void RunModelInfo(const std::string& path, bool json, int top) {
  const LoadedFile file(path);
  model::ModelView v;
  std::string error;
  if (!v.Open(file.bytes(), &error)) throw InputError(Where(path, 0, error));
  nlohmann::json meta = nlohmann::json::parse(v.metadata(), nullptr, false);
  if (meta.is_discarded()) meta = nlohmann::json::object();
  nlohmann::json out;
  out["model"] = path;
  out["bytes"] = file.bytes().size();
  out["format_version"] = v.header().version;
  const auto& c = v.camera();
  out["camera"] = {{"width", c.width}, {"height", c.height}, {"fx", c.fx},
                   {"fy", c.fy},       {"cx", c.cx},         {"cy", c.cy}};
  out["distance_m"] = {c.min_distance, c.max_distance};
  out["azimuth_deg"] = {c.azimuth_min, c.azimuth_max};
  out["elevation_deg"] = {c.elevation_min, c.elevation_max};
  out["roll_deg"] = {c.roll_min, c.roll_max};
  out["metadata"] = meta;
  out["objects"] = nlohmann::json::array();
  for (std::size_t oi = 0; oi < v.objects().size(); ++oi) {
    const auto& o = v.objects()[oi];
    nlohmann::json jo{{"name", std::string(v.ObjectName(oi))},
                      {"vertices", o.vertex_count},
                      {"edges", o.edge_count},
                      {"faces", o.face_count},
                      {"symmetry", o.symmetry == 1 ? "cube" : "none"},
                      {"view_classes", nlohmann::json::array()}};
    for (std::uint32_t k = 0; k < o.view_class_count; ++k) {
      const auto& vc = v.view_classes()[o.view_class_begin + k];
      nlohmann::json jc{{"index", k},
                        {"prior", vc.prior},
                        {"views", vc.view_count},
                        {"spread_deg", vc.spread_deg},
                        {"triplets", vc.triplet_count},
                        {"accept_min_matched", vc.accept_min_matched},
                        {"accept_min_explained", vc.accept_min_explained},
                        {"best_triplets", nlohmann::json::array()}};
      for (std::uint32_t j = 0;
           j < std::min<std::uint32_t>(vc.triplet_count, static_cast<std::uint32_t>(top)); ++j) {
        const auto& t = v.triplets()[vc.triplet_begin + j];
        nlohmann::json mu = nlohmann::json::array(), sigma = nlohmann::json::array();
        for (int p = 0; p < 8; ++p) {
          mu.push_back(std::round(t.mu[p] * 1e4) / 1e4);
          sigma.push_back(std::round(t.sigma[p] * 1e4) / 1e4);
        }
        jc["best_triplets"].push_back({{"edges", {t.edge[0], t.edge[1], t.edge[2]}},
                                       {"rank", t.rank},
                                       {"p_t", t.p_t},
                                       {"distinctiveness", t.distinctiveness},
                                       {"mu", mu},
                                       {"sigma", sigma}});
      }
      jo["view_classes"].push_back(jc);
    }
    out["objects"].push_back(jo);
  }
  if (json) {
    std::printf("%s\n", JsonText(out).c_str());
    return;
  }
  std::printf("%s: tribors model v%u, %zu bytes, camera %ux%u fx=%.1f, distance %.3f..%.3f m\n",
              path.c_str(), v.header().version, file.bytes().size(), c.width, c.height, c.fx,
              c.min_distance, c.max_distance);
  // The metadata is free JSON text: a field of another type than written, or text that is not
  // UTF-8, is shown as "?" or with replacement characters, not a json type_error.
  const auto text = [](const nlohmann::json& j, const char* key) -> std::string {
    if (!j.is_object()) return "?";
    const auto it = j.find(key);
    if (it == j.end()) return "?";
    const std::string s = it->is_string() ? it->get<std::string>() : JsonText(*it);
    return EscapeControl(s);
  };
  if (meta.is_object() && meta.contains("tool")) {
    const auto source = meta.find("source");
    std::printf("  trained by %s from %s (seed %s)\n", text(meta, "tool").c_str(),
                source != meta.end() ? text(*source, "path").c_str() : "?",
                text(meta, "seed").c_str());
  }
  for (const auto& jo : out["objects"]) {
    std::printf("  object %s: %d vertices, %d edges, %d faces, symmetry %s, %zu view classes\n",
                jo["name"].get<std::string>().c_str(), jo["vertices"].get<int>(),
                jo["edges"].get<int>(), jo["faces"].get<int>(),
                jo["symmetry"].get<std::string>().c_str(), jo["view_classes"].size());
    for (const auto& jc : jo["view_classes"]) {
      std::printf("    class %2d: prior %.3f, %3d views, spread %4.1f deg, %3d triplets",
                  jc["index"].get<int>(), jc["prior"].get<double>(), jc["views"].get<int>(),
                  jc["spread_deg"].get<double>(), jc["triplets"].get<int>());
      if (!jc["best_triplets"].empty()) {
        const auto& t = jc["best_triplets"][0];
        std::printf("  best: edges %s p_T %.2f distinct. %.1f", t["edges"].dump().c_str(),
                    t["p_t"].get<double>(), t["distinctiveness"].get<double>());
      }
      std::printf("\n");
    }
  }
}

}  // namespace

void AddTrainCommand(CLI::App& app) {
  auto a = std::make_shared<TrainArgs>();
  CLI::App* cmd = app.add_subcommand(
      "train", "Compile a CAD model into a binary model file (.trbm) from synthetic renders");
  cmd->add_option("cad", a->cad, "CAD model (.cao, .stl, .obj, .ply)")->required();
  cmd->add_option("-o,--output", a->out, "model file to write (.trbm)")->required();
  cmd->add_option("--camera", a->camera, "camera calibration (OpenCV YAML)")->required();
  AddViewRangeOptions(cmd, &a->range);
  cmd->add_option("--views", a->views, "viewing directions sampled for the view classes");
  cmd->add_option("--renders", a->renders, "training renders per view class");
  AddSeedOption(cmd, &a->seed, "random seed (results are deterministic for a seed)");
  cmd->add_option("--threads", a->threads, "worker threads (0 = all cores)");
  cmd->add_option("--binning", a->binning,
                  "train for the camera's frames binned by this factor, 1..4 (recognition then "
                  "bins them too: for high-resolution sensors)");
  cmd->add_option("--scale", a->scale, "CAD unit scale (0.001 for mm models)");
  cmd->add_option("--symmetry", a->symmetry, "object symmetry: auto, none, cube");
  cmd->add_flag("-q,--quiet", a->quiet, "no progress output");
  cmd->callback([a]() {
    a->command_line = CommandLine();
    RunTrain(*a);
  });

  CLI::App* model = app.add_subcommand("model", "Inspect model files");
  model->require_subcommand(1);
  auto path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  auto top = std::make_shared<int>(3);
  CLI::App* info = model->add_subcommand(
      "info", "Objects, view classes, triplets and training metadata of a model");
  info->add_option("model", *path, "model file (.trbm)")->required();
  info->add_flag("--json", *json, "one JSON object");
  info->add_option("--top", *top, "best triplets shown per view class");
  info->callback([path, json, top]() {
    if (*top < 0 || *top > 1000)  // -5 was taken as 0
      BadOption("--top", *top, "a count in 0..1000");
    RunModelInfo(*path, *json, *top);
  });
}

}  // namespace tribors::tools
