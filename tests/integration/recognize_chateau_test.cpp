// A part that is not a cube: the ViSP chateau (a box-shaped tower, nearly a square prism, on a
// flat floor plate), trained in-process and recognized on its own cluttered, textured renders.
// Its tower looks the same turned by any of its 7 near-symmetries, and only the floor plate,
// often faint, tells the poses apart: verifying the accepted pose's turns
// (RecognizerOptions::near_symmetries) must find more true poses and report fewer wrong ones.
// Its view classes spread up to 36 deg: starting each hypothesis from the best fitting of the
// class's tilted views (RecognizerOptions::start_tilt_rings) must find more true poses than
// starting from the class centre (measured: 48 correct and 2 wrong against 40 and 0; more
// hypotheses reach a pose, a few of them a turned one).
#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "core/model/model_view.hpp"
#include "core/recognizer.hpp"
#include "core/wireframe/near_symmetry.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/eval/line_recall.hpp"
#include "tools/eval/pose_eval.hpp"
#include "tools/render/renderer.hpp"
#include "tools/render/view_sampling.hpp"
#include "tools/train/model_builder.hpp"
#include "tools/train/trainer.hpp"

namespace tribors::tools {
namespace {

TEST(RecognizeChateau, TurnedPosesOfTheNearSymmetricTowerAreVerified) {
  const Wireframe chateau = LoadCad(test::VispPath("mbt-depth/Castle-simu/Models/chateau.cao"));
  EXPECT_EQ(FindNearSymmetries(chateau).size(), 7u);
  const Camera camera = LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  TrainOptions o;
  o.range.centre = 0.5 * (chateau.BoundsMin() + chateau.BoundsMax());
  o.range.distance_min_m = 0.41;
  o.range.distance_max_m = 0.71;
  o.classes.views = 120;
  o.renders_per_class = 8;
  o.threads = 2;
  const TrainResult trained = Train(chateau, camera, o);
  const model::SerializedModel bytes =
      model::Serialize(BuildModelData(chateau, camera, o, trained, {}, 0));
  model::ModelView view;
  std::string error;
  ASSERT_TRUE(view.Open({bytes.data(), bytes.size_bytes}, &error)) << error;

  Renderer renderer(chateau, camera);
  std::vector<cv::Mat> images;
  std::vector<Pose> truth;
  for (const Pose& p : SampleViews(o.range, 60, 16)) {
    SceneParams scene;
    scene.seed = 500 + images.size();
    scene.texture = true;
    scene.clutter = true;
    images.push_back(renderer.Render(p, scene).clone());
    truth.push_back(p);
  }
  SteadyClock clock;
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  const std::vector<Eigen::Matrix3d> none = SymmetryRotations(Symmetry::kNone);
  auto grade = [&](bool near_symmetries, int start_tilt_rings, int* correct, int* wrong) {
    RecognizerOptions options;
    options.near_symmetries = near_symmetries;
    options.start_tilt_rings = start_tilt_rings;
    Recognizer rec(view, camera, limits, options, clock);
    ASSERT_TRUE(rec.ok()) << rec.error();
    *correct = *wrong = 0;
    for (std::size_t i = 0; i < images.size(); ++i) {
      const Result r = rec.Recognize(View(images[i]));
      if (r.status != Status::kMatch) continue;
      const PoseError e =
          ComparePoses(r.camera_from_model, truth[i], chateau, camera, none, o.range.centre);
      ++(e.max_reprojection_px <= 5 ? *correct : *wrong);
    }
  };
  const int tilts = RecognizerOptions{}.start_tilt_rings;
  ASSERT_GT(tilts, 0);
  int correct_on = 0, wrong_on = 0, correct_off = 0, wrong_off = 0;
  grade(true, tilts, &correct_on, &wrong_on);
  grade(false, tilts, &correct_off, &wrong_off);
  std::printf("chateau, 60 renders: %d correct, %d wrong with the turned poses; %d, %d without\n",
              correct_on, wrong_on, correct_off, wrong_off);
  EXPECT_GT(correct_on, correct_off);
  EXPECT_LT(wrong_on, wrong_off);

  int correct_centre = 0, wrong_centre = 0;
  grade(true, 0, &correct_centre, &wrong_centre);
  std::printf("chateau, 60 renders: %d correct, %d wrong from the class centres alone\n",
              correct_centre, wrong_centre);
  EXPECT_GE(correct_on, correct_centre + 5);
  EXPECT_LE(wrong_on, wrong_centre + 2);
}

// The 40 images of ViSP's mbt-depth/Castle-simu: the chateau rendered by another renderer than
// ours, with its camera poses. A model trained for that camera on our renders recognizes most of
// them, more with the tilted starts than from the class centres (this test's small training:
// 31 against 25 of 40, none wrong; `tribors train`'s full one: 38 against 22, README).
TEST(RecognizeChateau, CastleSimuImagesOfAnotherRenderer) {
  const Wireframe chateau = LoadCad(test::VispPath("mbt-depth/Castle-simu/Models/chateau.cao"));
  const Camera camera = CastleSimuCamera();
  TrainOptions o;
  o.range.centre = 0.5 * (chateau.BoundsMin() + chateau.BoundsMax());
  o.range.distance_min_m = 0.35;
  o.range.distance_max_m = 0.7;
  o.classes.views = 120;
  o.renders_per_class = 8;
  o.threads = 2;
  const TrainResult trained = Train(chateau, camera, o);
  const model::SerializedModel bytes =
      model::Serialize(BuildModelData(chateau, camera, o, trained, {}, 0));
  model::ModelView view;
  std::string error;
  ASSERT_TRUE(view.Open({bytes.data(), bytes.size_bytes}, &error)) << error;

  const std::vector<GtImage> gt = CastleSimuGroundTruth(test::VispPath(""));
  ASSERT_EQ(gt.size(), 40u);
  std::vector<cv::Mat> images;
  for (const GtImage& g : gt)
    images.push_back(ReadGrey(g.image_path));
  SteadyClock clock;
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  const std::vector<Eigen::Matrix3d> none = SymmetryRotations(Symmetry::kNone);
  auto grade = [&](int start_tilt_rings, int* correct, int* wrong) {
    RecognizerOptions options;
    options.start_tilt_rings = start_tilt_rings;
    Recognizer rec(view, camera, limits, options, clock);
    ASSERT_TRUE(rec.ok()) << rec.error();
    *correct = *wrong = 0;
    for (std::size_t i = 0; i < images.size(); ++i) {
      const Result r = rec.Recognize(View(images[i]));
      if (r.status != Status::kMatch) continue;
      const PoseError e = ComparePoses(r.camera_from_model, gt[i].camera_from_model, chateau,
                                       camera, none, o.range.centre);
      ++(e.max_reprojection_px <= 5 ? *correct : *wrong);
    }
  };
  int correct = 0, wrong = 0, correct_centre = 0, wrong_centre = 0;
  grade(RecognizerOptions{}.start_tilt_rings, &correct, &wrong);
  grade(0, &correct_centre, &wrong_centre);
  std::printf("Castle-simu, 40 images: %d correct, %d wrong; from the class centres %d, %d\n",
              correct, wrong, correct_centre, wrong_centre);
  EXPECT_GE(correct, 28);
  EXPECT_GE(correct, correct_centre + 4);
  EXPECT_LE(wrong, 2);
}

}  // namespace
}  // namespace tribors::tools
