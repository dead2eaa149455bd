// Recognition end to end on the real ViSP cube sequence with a model trained on renders only.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "core/model/model_view.hpp"
#include "core/model/model_wireframe.hpp"
#include "core/recognizer.hpp"
#include "tests/support/cube_model.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/eval/pose_eval.hpp"
#include "tools/render/view_sampling.hpp"
#include "tools/train/model_builder.hpp"
#include "tools/train/trainer.hpp"

namespace tribors::tools {
namespace {

TEST(RecognizeCube, RealFramesTrainedOnRendersOnly) {
  const test::CubeModel m = test::TrainCubeModel(0.8, 200, 16);
  const Wireframe& cube = m.cube;
  const Camera& cam = m.camera;
  const model::SerializedModel& bytes = m.bytes;
  if (const char* keep = std::getenv("TRIBORS_KEEP_MODEL"))  // for manual profiling runs
    WriteModelFile(keep, BuildModelData(cube, cam, m.options, m.trained, {}, 1));
  model::ModelView view;
  std::string error;
  ASSERT_TRUE(view.Open({bytes.data(), bytes.size_bytes}, &error)) << error;

  SteadyClock clock;
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  Recognizer rec(view, cam, limits, {}, clock);
  ASSERT_TRUE(rec.ok()) << rec.error();
  std::map<int, Pose> truth;
  for (const auto& p : ReadPoses(test::DataPath("visp-cube/reference_poses.txt")))
    truth[p.frame] = p.camera_from_model;
  const auto syms = SymmetryRotations(Symmetry::kCube);
  const Eigen::Vector3d centre = 0.5 * (cube.BoundsMin() + cube.BoundsMax());
  int correct = 0, n = 0;
  for (int f = 0; f <= 185; f += 5) {
    char name[64];
    std::snprintf(name, sizeof name, "mbt/cube/image%04d.pgm", f);
    const cv::Mat img = ReadGrey(test::VispPath(name));
    const Result res = rec.Recognize(View(img));
    ++n;
    double err = -1;
    if (res.status == Status::kMatch) {
      err = ComparePoses(res.camera_from_model, truth.at(f), cube, cam, syms, centre)
                .max_reprojection_px;
      correct += err <= 5.0;
    }
    std::printf(
        "frame %3d: %s %s score %.2f lines %d hyp %d err %.1f px, %.1f ms (segments %d, %.1f ms)\n",
        f, ToString(res.status), ToString(res.reason), res.score, res.lines_matched, res.hypotheses,
        err, res.time_ns * 1e-6, res.segments, res.segments_ns * 1e-6);
  }
  std::printf("correct %d / %d\n", correct, n);
  // Regression gate, below the 95% target (see README for the full-sequence figure).
  EXPECT_GE(correct, n * 85 / 100);
}

}  // namespace
}  // namespace tribors::tools
