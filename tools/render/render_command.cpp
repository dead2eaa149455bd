// `tribors render CAD --camera CALIB.yaml -o DIR (--poses FILE | --views N [ranges])`: synthetic
// images of a CAD model with ground truth (renderer.hpp describes the image model). For image i:
//   DIR/render_%05d.png (or .pgm)
//   DIR/render_%05d.json  {"image", "index", "seed", "pose": {"R": [9, row-major], "t": [3]},
//                          "camera": {"width", "height", "fx", "fy", "cx", "cy",
//                                     "distortion": [k1, k2, p1, p2, k3]},
//                          "edges": [{"edge": id, "kind": "silhouette"|"crease"|"flat"|"wire",
//                                     "p0": [x, y], "p1": [x, y], "s": [s0, s1],
//                                     "contrast": grey levels, "coincident": bool}, ...]}
//   DIR/poses.txt         `i tx ty tz rx ry rz` per image (camera-from-model; ReadPoses format)
// Pixels follow OpenCV (the centre of the top-left pixel is (0, 0)); p0/p1 are the (distorted)
// projections of the visible piece's 3D end points, s0/s1 its range along the model edge, contrast
// its median grey step in the scene before occluders, blur and noise (StepContrast() on
// Renderer::SceneImage(): what the lighting gives the edge, to set against --noise; null for a
// piece shorter than 7 px), coincident whether the verifier folds it into a longer piece of another
// edge (core MarkCoincident() with RecognizerOptions' coincident_px and final-round angle: a face
// seen edge-on shows one image edge, not two). Image i depends on (--seed, i) only, so any
// --threads gives the same files.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/recognizer.hpp"
#include "core/wireframe/visibility.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/cli/commands.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/json_text.hpp"
#include "tools/common/step_contrast.hpp"
#include "tools/render/random.hpp"
#include "tools/render/renderer.hpp"
#include "tools/render/view_options.hpp"
#include "tools/render/view_sampling.hpp"

namespace tribors::tools {
namespace {

using Json = nlohmann::ordered_json;  // keys in the documented order

struct RenderOptions {
  std::string cad, camera, out, poses;
  int views = 0;
  const CLI::Option* views_option = nullptr;  // to tell `--views 0` from no --views
  std::string sampling = "random";
  ViewRangeArgs view;  // --azimuth --elevation --roll --distance --up
  std::uint64_t seed = 1;
  double scale = 1.0;
  std::string format = "png";
  bool clutter = false, texture = false, no_shadows = false;
  int lights = 1, aa = SceneParams{}.samples, threads = 1, occluders = 0;
  double occluder_size = SceneParams{}.occluder_size;
  double blur = SceneParams{}.blur_sigma_px;
  double noise = SceneParams{}.noise_sigma;
  double min_edge_px = 0.5;
};

Json CameraJson(const Camera& c) {
  const Distortion& d = c.distortion();
  return {{"width", c.width()},
          {"height", c.height()},
          {"fx", c.fx()},
          {"fy", c.fy()},
          {"cx", c.cx()},
          {"cy", c.cy()},
          {"distortion", {d.k1, d.k2, d.p1, d.p2, d.k3}}};
}

std::string Str(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

double Round4(double v) {
  return std::round(v * 1e4) / 1e4;
}

double Round2(double v) {
  return std::round(v * 1e2) / 1e2;
}

Json GroundTruth(const std::string& image, int index, std::uint64_t seed, const Pose& pose,
                 const Camera& camera, std::span<const VisiblePiece> pieces,
                 const cv::Mat& scene_grey) {
  Json R = Json::array(), t = Json::array();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      R.push_back(pose.R(r, c));
  for (int i = 0; i < 3; ++i)
    t.push_back(pose.t[i]);
  // As the verifier marks them at its final matching round.
  std::vector<VisiblePiece> marked(pieces.begin(), pieces.end());
  const RecognizerOptions verifier;
  MarkCoincident(marked, verifier.coincident_px, verifier.round_angle_deg[3]);
  Json edges = Json::array();
  for (const VisiblePiece& p : marked) {
    const double contrast = StepContrast(scene_grey, p.p0, p.p1);
    edges.push_back({{"edge", p.edge},
                     {"kind", EdgeKindName(p.kind)},
                     {"p0", {Round4(p.p0.x()), Round4(p.p0.y())}},
                     {"p1", {Round4(p.p1.x()), Round4(p.p1.y())}},
                     {"s", {p.s0, p.s1}},
                     {"contrast", contrast >= 0 ? Json(Round2(contrast)) : Json()},
                     {"coincident", p.coincident}});
  }
  return {{"image", image},
          {"index", index},
          {"seed", seed},
          {"pose", {{"R", R}, {"t", t}}},
          {"camera", CameraJson(camera)},
          {"edges", edges}};
}

void RunRender(const RenderOptions& o) {
  // Option values first (cheap, and named in the message), then the files.
  if (o.format != "png" && o.format != "pgm") BadOption("--format", o.format, "png or pgm");
  if (o.sampling != "random" && o.sampling != "fibonacci")
    BadOption("--sampling", o.sampling, "random or fibonacci");
  if (!(o.scale > 0) || !std::isfinite(o.scale)) BadOption("--scale", Str(o.scale), "a factor > 0");
  if (o.lights < 1 || o.lights > kMaxLights)
    BadOption("--lights", o.lights, "1.." + std::to_string(kMaxLights));
  if (o.aa != 1 && o.aa != 4 && o.aa != 8 && o.aa != 16)
    BadOption("--aa", o.aa, "1, 4, 8 or 16 samples per pixel");
  if (!(o.blur >= 0 && o.blur <= 20)) BadOption("--blur", Str(o.blur), "0..20 pixels");
  if (!(o.noise >= 0 && o.noise <= 100)) BadOption("--noise", Str(o.noise), "0..100 grey levels");
  if (o.threads < 1 || o.threads > 256) BadOption("--threads", o.threads, "1..256");
  if (o.occluders < 0 || o.occluders > 16) BadOption("--occluders", o.occluders, "0..16");
  if (!(o.occluder_size > 0 && o.occluder_size <= 2))
    BadOption("--occluder-size", Str(o.occluder_size), "a size in (0, 2]");
  if (!(o.min_edge_px >= 0 && std::isfinite(o.min_edge_px)))
    BadOption("--min-edge", Str(o.min_edge_px), "a length >= 0 pixels");
  const bool sampled = o.views_option && o.views_option->count() > 0;
  if (!o.poses.empty() && (sampled || o.view.any() || o.sampling != "random" || o.view.up != "z"))
    throw CLI::ValidationError("--poses",
                               "cannot be combined with --views, --sampling, --azimuth, "
                               "--elevation, --roll, --distance or --up");
  if (sampled && (o.views <= 0 || o.views > 100000))
    BadOption("--views", o.views, "a count of 1..100000 renders");
  (void)ParseViewAngles(o.view);  // validates the ranges before any file is read

  const Camera camera = LoadCalibration(o.camera);
  CadOptions cad_options;
  cad_options.scale = o.scale;
  std::vector<std::string> cad_notes;
  Wireframe model = LoadCad(o.cad, cad_options, &cad_notes);
  for (const std::string& n : cad_notes)  // what the import dropped or doubts: not silent
    std::fprintf(stderr, "tribors render: note: %s\n", n.c_str());
  if (model.triangles.empty())
    throw InputError(Where(o.cad, 0, "the model has no faces to render"));
  if (o.poses.empty() && !sampled)
    throw CLI::ValidationError("--views", "expected --poses FILE or --views N");

  // Poses.
  std::vector<Pose> poses;
  if (!o.poses.empty()) {
    for (const PoseRecord& r : ReadPoses(o.poses))
      poses.push_back(r.camera_from_model);
  } else {
    const ViewRange range = ResolveViewRange(o.view, model, camera);
    poses = o.sampling == "fibonacci" ? FibonacciViews(range, o.views)
                                      : SampleViews(range, o.views, MixSeed(o.seed, ~0ull));
  }

  // What it writes into -o: poses.txt, render_NNNNN.<format> and .json. None may be an input:
  // a poses file there was rewritten (renumbered), a calibration named render_00000.json
  // overwritten.
  for (const auto& [input, option] : {std::pair{&o.cad, "cad"}, std::pair{&o.camera, "--camera"},
                                      std::pair{&o.poses, "--poses"}}) {
    if (input->empty()) continue;
    const std::filesystem::path p(*input);
    if (ResolvedPath(p.parent_path().empty() ? "." : p.parent_path().string()) !=
        ResolvedPath(o.out))
      continue;
    const std::string name = p.filename().string();
    bool clash = name == "poses.txt";
    const std::size_t dot = name.rfind('.');
    if (name.rfind("render_", 0) == 0 && dot != std::string::npos && dot > 7) {
      const std::string digits = name.substr(7, dot - 7), ext = name.substr(dot + 1);
      std::size_t index = 0;
      const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), index);
      clash = clash || (ec == std::errc() && end == digits.data() + digits.size() &&
                        index < poses.size() && (ext == "json" || ext == o.format));
    }
    if (clash)
      BadOption(
          "-o", o.out,
          std::string("a directory where the renders do not overwrite ") + option + " " + *input);
  }
  std::error_code ec;
  std::filesystem::create_directories(o.out, ec);
  if (!std::filesystem::is_directory(o.out))
    throw InputError(Where(o.out, 0, "cannot create the output directory"));

  SceneParams base;
  base.clutter = o.clutter;
  base.texture = o.texture;
  base.shadows = !o.no_shadows;
  base.random_lights = o.lights;
  base.samples = o.aa;
  base.blur_sigma_px = o.blur;
  base.noise_sigma = o.noise;
  if (o.noise == 0) base.noise_gain = 0;
  base.occluders = o.occluders;
  base.occluder_size = o.occluder_size;

  // Workers: one Renderer each; image i depends on (seed, i) only, not on the thread.
  cv::setNumThreads(0);
  const auto start = std::chrono::steady_clock::now();
  std::atomic<std::size_t> next{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto work = [&] {
    try {
      Renderer renderer(model, camera);
      cv::Mat scene_grey;
      for (std::size_t i; (i = next.fetch_add(1)) < poses.size();) {
        SceneParams scene = base;
        scene.seed = MixSeed(o.seed, i);
        char name[32];
        std::snprintf(name, sizeof name, "render_%05zu", i);
        const std::string image = std::string(name) + "." + o.format;
        WriteImage(o.out + "/" + image, renderer.Render(poses[i], scene));
        renderer.SceneImage().convertTo(scene_grey, CV_8UC1);  // rounded, saturated
        const auto gt = GroundTruth(image, static_cast<int>(i), scene.seed, poses[i], camera,
                                    renderer.OccludedEdges(poses[i], o.min_edge_px), scene_grey);
        const std::string json_path = o.out + "/" + name + ".json";
        std::ofstream(json_path) << JsonText(gt) << '\n';
        if (!std::ifstream(json_path)) throw InputError(Where(json_path, 0, "cannot write"));
      }
    } catch (...) {
      const std::lock_guard lock(failure_mutex);
      if (!failure) failure = std::current_exception();
      next = poses.size();
    }
  };
  const int threads =
      std::min<int>(o.threads, static_cast<int>(std::max<std::size_t>(1, poses.size())));
  std::vector<std::thread> pool;
  for (int k = 1; k < threads; ++k)
    pool.emplace_back(work);
  work();
  for (auto& t : pool)
    t.join();
  if (failure) std::rethrow_exception(failure);

  std::vector<PoseRecord> records(poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i)
    records[i] = {static_cast<int>(i), poses[i]};
  WritePoses(o.out + "/poses.txt", records);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("rendered %zu images into %s (%.1f images/s)\n", poses.size(), o.out.c_str(),
              poses.size() / std::max(seconds, 1e-9));
}

}  // namespace

void AddRenderCommand(CLI::App& app) {
  auto opt = std::make_shared<RenderOptions>();
  CLI::App* cmd = app.add_subcommand(
      "render",
      "Render synthetic grey images of a CAD model with ground truth (pose, visible edges)");
  cmd->add_option("cad", opt->cad, "CAD model (.cao, .stl, .obj, .ply)")->required();
  cmd->add_option("--camera", opt->camera, "camera calibration (OpenCV YAML)")->required();
  cmd->add_option("-o,--output", opt->out, "output directory (created when missing)")->required();
  cmd->add_option("--poses", opt->poses,
                  "poses file: `[frame] tx ty tz rx ry rz` lines (camera-from-model, m, rvec)");
  opt->views_option =
      cmd->add_option("--views", opt->views, "number of views sampled over the view sphere");
  cmd->add_option("--sampling", opt->sampling, "view sampling: random (default) or fibonacci");
  AddViewRangeOptions(cmd, &opt->view);
  AddSeedOption(cmd, &opt->seed, "random seed (views, lights, clutter, noise)");
  cmd->add_option("--scale", opt->scale, "CAD units to metres (e.g. 0.001 for mm)");
  cmd->add_option("--format", opt->format, "image format: png (default) or pgm");
  cmd->add_flag("--clutter", opt->clutter, "random cluttered background");
  cmd->add_flag("--texture", opt->texture, "procedural surface texture");
  cmd->add_flag("--no-shadows", opt->no_shadows, "no cast shadows");
  cmd->add_option("--lights", opt->lights, "number of random lights (default 1)");
  cmd->add_option("--aa", opt->aa, "anti-aliasing samples per pixel: 1, 4, 8 (default), 16");
  cmd->add_option("--blur", opt->blur, "Gaussian blur sigma [px]");
  cmd->add_option("--noise", opt->noise, "sensor noise sigma [grey levels] (0 = none)");
  cmd->add_option("--min-edge", opt->min_edge_px, "shortest ground-truth edge piece [px]");
  cmd->add_option("--occluders", opt->occluders,
                  "random grey quadrilaterals in front of the part, each over part of its outline "
                  "(0..16; the ground truth leaves out what they cover)");
  cmd->add_option("--occluder-size", opt->occluder_size,
                  "occluder size relative to the part's image radius (0, 2], default 0.35");
  cmd->add_option("--threads", opt->threads, "worker threads (default 1)");
  cmd->callback([opt] { RunRender(*opt); });
}

}  // namespace tribors::tools
