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

/// The chateau's CAD model, a model of it trained in-process for `camera` (120 views, 8 renders
/// a class: smaller than `tribors train`'s default, for the test's time) and its grading.
class Chateau {
 public:
  Chateau(const Camera& camera, double distance_min_m, double distance_max_m)
      : model_(LoadCad(test::VispPath("mbt-depth/Castle-simu/Models/chateau.cao"))),
        camera_(camera) {
    options_.range.centre = 0.5 * (model_.BoundsMin() + model_.BoundsMax());
    options_.range.distance_min_m = distance_min_m;
    options_.range.distance_max_m = distance_max_m;
    options_.classes.views = 120;
    options_.renders_per_class = 8;
    options_.threads = 2;
    const TrainResult trained = Train(model_, camera_, options_);
    bytes_ = model::Serialize(BuildModelData(model_, camera_, options_, trained, {}, 0));
    opened_ = view_.Open({bytes_.data(), bytes_.size_bytes}, &error_);
  }

  Chateau(const Chateau&) = delete;  // view_ reads bytes_
  Chateau& operator=(const Chateau&) = delete;

  [[nodiscard]] bool opened() const { return opened_; }
  [[nodiscard]] const std::string& error() const { return error_; }
  [[nodiscard]] const Wireframe& model() const { return model_; }
  [[nodiscard]] const ViewRange& range() const { return options_.range; }

  /// Recognizes each image with `options` (no time budget) and counts the matches within 5 px
  /// of its true pose (no symmetry) as correct, the others as wrong.
  void Grade(const RecognizerOptions& options, const std::vector<cv::Mat>& images,
             const std::vector<Pose>& truth, int* correct, int* wrong) const {
    SteadyClock clock;
    RecognizerLimits limits;
    limits.time_budget_ms = 0;
    Recognizer rec(view_, camera_, limits, options, clock);
    ASSERT_TRUE(rec.ok()) << rec.error();
    const std::vector<Eigen::Matrix3d> none = SymmetryRotations(Symmetry::kNone);
    *correct = *wrong = 0;
    for (std::size_t i = 0; i < images.size(); ++i) {
      const Result r = rec.Recognize(View(images[i]));
      if (r.status != Status::kMatch) continue;
      const PoseError e =
          ComparePoses(r.camera_from_model, truth[i], model_, camera_, none, options_.range.centre);
      ++(e.max_reprojection_px <= 5 ? *correct : *wrong);
    }
  }

 private:
  Wireframe model_;
  Camera camera_;
  TrainOptions options_;
  model::SerializedModel bytes_;
  model::ModelView view_;
  std::string error_;
  bool opened_ = false;
};

RecognizerOptions With(bool near_symmetries, int start_tilt_rings) {
  RecognizerOptions o;
  o.near_symmetries = near_symmetries;
  o.start_tilt_rings = start_tilt_rings;
  return o;
}

TEST(RecognizeChateau, TurnedPosesOfTheNearSymmetricTowerAreVerified) {
  const Camera camera = LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  const Chateau chateau(camera, 0.41, 0.71);
  ASSERT_TRUE(chateau.opened()) << chateau.error();
  EXPECT_EQ(FindNearSymmetries(chateau.model()).size(), 7u);

  Renderer renderer(chateau.model(), camera);
  std::vector<cv::Mat> images;
  std::vector<Pose> truth;
  for (const Pose& p : SampleViews(chateau.range(), 60, 16)) {
    SceneParams scene;
    scene.seed = 500 + images.size();
    scene.texture = true;
    scene.clutter = true;
    images.push_back(renderer.Render(p, scene).clone());
    truth.push_back(p);
  }
  const int tilts = RecognizerOptions{}.start_tilt_rings;
  ASSERT_GT(tilts, 0);
  int correct_on = 0, wrong_on = 0, correct_off = 0, wrong_off = 0;
  chateau.Grade(With(true, tilts), images, truth, &correct_on, &wrong_on);
  chateau.Grade(With(false, tilts), images, truth, &correct_off, &wrong_off);
  std::printf("chateau, 60 renders: %d correct, %d wrong with the turned poses; %d, %d without\n",
              correct_on, wrong_on, correct_off, wrong_off);
  EXPECT_GT(correct_on, correct_off);
  EXPECT_LT(wrong_on, wrong_off);

  int correct_centre = 0, wrong_centre = 0;
  chateau.Grade(With(true, 0), images, truth, &correct_centre, &wrong_centre);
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
  const Chateau chateau(CastleSimuCamera(), 0.35, 0.7);
  ASSERT_TRUE(chateau.opened()) << chateau.error();
  const std::vector<GtImage> gt = CastleSimuGroundTruth(test::VispPath(""));
  ASSERT_EQ(gt.size(), 40u);
  std::vector<cv::Mat> images;
  std::vector<Pose> truth;
  for (const GtImage& g : gt) {
    images.push_back(ReadGrey(g.image_path));
    truth.push_back(g.camera_from_model);
  }
  int correct = 0, wrong = 0, correct_centre = 0, wrong_centre = 0;
  chateau.Grade(RecognizerOptions{}, images, truth, &correct, &wrong);
  chateau.Grade(With(true, 0), images, truth, &correct_centre, &wrong_centre);
  std::printf("Castle-simu, 40 images: %d correct, %d wrong; from the class centres %d, %d\n",
              correct, wrong, correct_centre, wrong_centre);
  EXPECT_GE(correct, 28);
  EXPECT_GE(correct, correct_centre + 4);
  EXPECT_LE(wrong, 2);
}

}  // namespace
}  // namespace tribors::tools
