// A small end-to-end training run on the real cube model: view classes, renders, segments,
// correspondences, statistics, and a model file that loads.
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <opencv2/core.hpp>

#include "core/model/model_view.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"
#include "tools/train/model_builder.hpp"
#include "tools/train/trainer.hpp"

namespace tribors::tools {
namespace {

TrainOptions SmallOptions(const Wireframe& model, int threads) {
  TrainOptions o;
  o.range.centre = 0.5 * (model.BoundsMin() + model.BoundsMax());
  o.range.distance_min_m = 0.4;
  o.range.distance_max_m = 0.6;
  o.classes.views = 60;
  o.renders_per_class = 8;
  o.seed = 7;
  o.threads = threads;
  return o;
}

TEST(Train, CubeEndToEnd) {
  const Wireframe cube = LoadCad(test::VispPath("mbt/cube.cao"));
  const Camera cam = LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  const TrainOptions o = SmallOptions(cube, 2);
  const auto start = std::chrono::steady_clock::now();
  const TrainResult r = Train(cube, cam, o);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("cube: %zu classes, %d renders in %.2f s\n", r.classes.size(), r.renders, s);
  ASSERT_GE(r.classes.size(), 4u);
  std::size_t triplets = 0;
  double matched = 0;
  for (const auto& c : r.classes) {
    triplets += c.statistics.triplets.size();
    matched += c.mean_matched_edges;
    for (const auto& t : c.statistics.triplets) {
      EXPECT_GE(t.p_t, 0.5);
      for (int p = 0; p < kNumTripletParams; ++p)
        EXPECT_GT(t.stats.sigma[p], 0.0);
    }
  }
  matched /= static_cast<double>(r.classes.size());
  std::printf("cube: %zu triplets, %.1f edges matched per render\n", triplets, matched);
  // A cube shows 7 or 9 edges; the extractor must find most of them in the renders.
  EXPECT_GE(matched, 5.0);
  EXPECT_GE(triplets, 4 * r.classes.size());

  ModelProvenance prov;
  prov.source_path = "cube.cao";
  const model::ModelData data = BuildModelData(cube, cam, o, r, prov, 1);
  const model::SerializedModel bytes = model::Serialize(data);
  model::ModelView v;
  std::string error;
  ASSERT_TRUE(v.Open({bytes.data(), bytes.size_bytes}, &error)) << error;
  EXPECT_EQ(v.view_classes().size(), r.classes.size());
  EXPECT_EQ(v.triplets().size(), triplets);
  EXPECT_EQ(v.ObjectName(0), "cube");
  EXPECT_EQ(v.objects()[0].symmetry, 1u);
}

TEST(Train, DeterministicForASeedWhateverTheThreadCount) {
  const Wireframe cube = LoadCad(test::VispPath("mbt/cube.cao"));
  const Camera cam = LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  TrainOptions o1 = SmallOptions(cube, 1), o2 = SmallOptions(cube, 2);
  o1.classes.views = o2.classes.views = 30;
  o1.renders_per_class = o2.renders_per_class = 4;
  const TrainResult a = Train(cube, cam, o1), b = Train(cube, cam, o2);
  ModelProvenance prov;
  o2.threads = o1.threads;  // the metadata records the option; compare everything else
  const auto da = model::Serialize(BuildModelData(cube, cam, o1, a, prov));
  const auto db = model::Serialize(BuildModelData(cube, cam, o2, b, prov));
  ASSERT_EQ(da.size_bytes, db.size_bytes);
  EXPECT_EQ(std::memcmp(da.data(), db.data(), da.size_bytes), 0);
}

// A class that kept no triplet is named, with the pruning step that emptied it; classes with
// triplets are not.
TEST(Train, EmptyClassWarningsNameTheClassAndThePruningStep) {
  TrainResult r;
  r.classes.resize(3);
  for (TrainedClass& c : r.classes) {
    c.view_class.members = {0, 1, 2, 3};
    c.view_class.prior = 0.1;
    c.view_class.spread_deg = 12;
    c.statistics.images = 24;
    c.statistics.candidates = 84;
    c.statistics.kept_after_p_t = 60;
    c.statistics.kept_after_sigma = 20;
    c.statistics.kept_after_distinctiveness = 20;
    c.statistics.triplets.resize(20);
  }
  EXPECT_TRUE(EmptyClassWarnings(r, StatisticsOptions{}).empty());
  TrainedClass& wide = r.classes[1];
  wide.view_class.spread_deg = 25;
  wide.statistics.kept_after_p_t = 84;
  wide.statistics.kept_after_sigma = 0;
  wide.statistics.kept_after_distinctiveness = 0;
  wide.statistics.triplets.clear();
  const std::vector<std::string> w = EmptyClassWarnings(r, StatisticsOptions{});
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0],
            "view class 1 (prior 0.100, 4 views, spread 25.0 deg) has no triplets: 84 candidates, "
            "84 seen together in >= 50% of its 24 renders, 0 with sigmas within 0.35 rad / 0.60, "
            "0 distinctive enough");
}

// Training renders at the camera's size, also above the line extractor's default maximum frame
// (1920 x 1200): a 5 MP camera used to give a model without a single triplet, because the
// extractor refused every render and training did not look at why.
TEST(Train, CameraLargerThanTheExtractorsDefaultFrame) {
  const Wireframe cube = LoadCad(test::VispPath("mbt/cube.cao"));
  const Camera vga = LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  const Camera large = vga.Scaled(3.2);  // 2048 x 1536
  ASSERT_GT(large.width(), SegmentDetectorOptions{}.max_width);
  TrainOptions o = SmallOptions(cube, 2);
  o.classes.views = 20;
  o.renders_per_class = 3;
  const TrainResult r = Train(cube, large, o);
  std::size_t triplets = 0;
  double matched = 0;
  for (const auto& c : r.classes) {
    triplets += c.statistics.triplets.size();
    matched += c.mean_matched_edges;
  }
  matched /= static_cast<double>(r.classes.size());
  std::printf("2048 x 1536: %zu classes, %zu triplets, %.1f edges matched per render\n",
              r.classes.size(), triplets, matched);
  EXPECT_GE(matched, 5.0);
  EXPECT_GE(triplets, 2 * r.classes.size());
  EXPECT_EQ(r.truncated_renders, 0);
}

// An image of another size than the camera's is refused, naming both sizes.
TEST(Train, ObservingAnImageOfAnotherSizeIsAnInputError) {
  const Wireframe cube = LoadCad(test::VispPath("mbt/cube.cao"));
  const Camera cam = LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  RenderObserver observer(cube, cam, TrainOptions{});
  const cv::Mat small(240, 320, CV_8UC1, cv::Scalar(128));
  try {
    observer.ObserveImage(small, Pose{});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "training image is 320x240, the camera's frame is 640x480");
  }
}

}  // namespace
}  // namespace tribors::tools
