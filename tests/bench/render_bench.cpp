// Renderer speed: the ViSP chateau at 640x480 on one thread, default scene settings, compared
// with variants measured in the same run. Target (issue 2, section 5): >= 50 images/s.
//
//   render_bench [CAD] [IMAGES]     (defaults: visp-images-data chateau.cao, 200)
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <opencv2/core/utility.hpp>
#include <string>
#include <vector>

#include "tests/support/test_paths.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/error.hpp"
#include "tools/render/renderer.hpp"
#include "tools/render/view_sampling.hpp"

namespace {

using namespace tribors;
using namespace tribors::tools;

struct Variant {
  const char* name;
  SceneParams scene;
};

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(0);  // OpenCV's blur/resize run on the calling thread: one core in total
  const std::string cad =
      argc > 1 ? argv[1] : test::VispPath("mbt-depth/Castle-simu/Models/chateau.cao");
  const int n = argc > 2 ? std::atoi(argv[2]) : 200;
  if (n <= 0) {
    std::fprintf(stderr, "render_bench: IMAGES must be > 0\n");
    return 2;
  }
  Wireframe model;
  try {
    model = LoadCad(cad);
  } catch (const InputError& e) {
    std::fprintf(stderr, "render_bench: %s\n", e.what());
    return 3;
  }
  const Camera camera(640, 480, 700, 700, 320, 240);  // the Castle-simu intrinsics
  Renderer renderer(model, camera);
  ViewRange range;
  range.centre = renderer.model_centre();
  range.up = Eigen::Vector3d::UnitY();  // the chateau stands on its y axis
  std::tie(range.distance_min_m, range.distance_max_m) =
      DefaultDistanceRange(camera, renderer.model_radius());
  const std::vector<Pose> poses = SampleViews(range, n, 1);

  std::vector<Variant> variants;
  variants.push_back({"default (clutter, AA, shadows, blur, noise)", SceneParams{}});
  variants.push_back({"clutter off", SceneParams{}});
  variants.back().scene.clutter = false;
  variants.push_back({"default + texture", SceneParams{}});
  variants.back().scene.texture = true;
  variants.push_back({"default + 3 lights", SceneParams{}});
  variants.back().scene.random_lights = 3;
  variants.push_back({"default, AA 16", SceneParams{}});
  variants.back().scene.samples = 16;
  variants.push_back({"minimal (AA 1, no shadows/clutter/blur/noise)", SceneParams{}});
  {
    SceneParams& s = variants.back().scene;
    s.samples = 1;
    s.shadows = false;
    s.clutter = false;
    s.blur_sigma_px = 0;
    s.noise_sigma = 0;
    s.noise_gain = 0;
  }

  std::printf("render_bench: %s, %zu triangles, %dx%d, %d images per variant, one thread\n",
              cad.c_str(), model.triangles.size(), camera.width(), camera.height(), n);
  std::printf(
      "default scene: samples %d, shadows %s, clutter %s (%d items), blur %.2f px, "
      "noise %.1f + %.2f*I\n",
      SceneParams{}.samples, SceneParams{}.shadows ? "on" : "off",
      SceneParams{}.clutter ? "on" : "off", SceneParams{}.clutter_items,
      SceneParams{}.blur_sigma_px, SceneParams{}.noise_sigma, SceneParams{}.noise_gain);
  // Variants take turns in rounds, so that a change of the machine's load (other jobs on shared
  // cores) spreads over all of them instead of skewing one ratio.
  std::uint64_t checksum = 0;
  for (Variant& v : variants)
    for (int i = 0; i < 5; ++i)
      renderer.Render(poses[i % n], v.scene);  // warm-up
  std::vector<double> seconds(variants.size(), 0.0);
  constexpr int kRounds = 10;
  for (int round = 0; round < kRounds; ++round) {
    const int first = round * n / kRounds, last = (round + 1) * n / kRounds;
    for (std::size_t k = 0; k < variants.size(); ++k) {
      SceneParams& scene = variants[k].scene;
      const auto start = std::chrono::steady_clock::now();
      for (int i = first; i < last; ++i) {
        scene.seed = static_cast<std::uint64_t>(i) + 1;
        checksum += renderer.Render(poses[i], scene).at<std::uint8_t>(240, 320);
      }
      seconds[k] += Seconds(start);
    }
  }
  const double base_rate = n / seconds[0];
  for (std::size_t k = 0; k < variants.size(); ++k) {
    const double rate = n / seconds[k];
    std::printf("  %-48s %7.1f images/s  %6.2f ms/image  %5.2fx default\n", variants[k].name, rate,
                1e3 / rate, rate / base_rate);
  }
  // Ground truth (core Visibility) per image, for completeness.
  std::size_t pieces = 0;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < n; ++i)
    pieces += renderer.VisibleEdges(poses[i]).size();
  std::printf("  %-48s %7.1f us/image (%.1f visible edge pieces per image)\n",
              "ground truth (Visibility)", 1e6 * Seconds(start) / n, double(pieces) / n);
  std::printf("target >= 50 images/s with the default scene: %s (checksum %llu)\n",
              base_rate >= 50 ? "met" : "MISSED", static_cast<unsigned long long>(checksum));
  return base_rate >= 50 ? 0 : 1;
}
