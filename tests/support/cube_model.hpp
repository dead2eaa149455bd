#pragma once
/// A cube model trained in-process from renders of the real ViSP `mbt/cube.cao`, for tests that
/// recognize the real cube sequence (header-only: the test must link tribors_train).

#include "tests/support/test_paths.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/calibration.hpp"
#include "tools/train/model_builder.hpp"
#include "tools/train/trainer.hpp"

namespace tribors::test {

struct CubeModel {
  Wireframe cube;
  Camera camera;
  tools::TrainOptions options;
  tools::TrainResult trained;
  model::SerializedModel bytes;
};

/// Full view sphere at 0.4..max_distance_m, `views` directions, `renders` per class, 2 threads.
inline CubeModel TrainCubeModel(double max_distance_m, int views, int renders) {
  CubeModel m;
  m.cube = tools::LoadCad(VispPath("mbt/cube.cao"));
  m.camera = tools::LoadCalibration(DataPath("visp-cube/camera.yaml"));
  m.options.range.centre = 0.5 * (m.cube.BoundsMin() + m.cube.BoundsMax());
  m.options.range.distance_min_m = 0.4;
  m.options.range.distance_max_m = max_distance_m;
  m.options.classes.views = views;
  m.options.renders_per_class = renders;
  m.options.threads = 2;
  m.trained = tools::Train(m.cube, m.camera, m.options);
  m.bytes = model::Serialize(tools::BuildModelData(m.cube, m.camera, m.options, m.trained, {}, 1));
  return m;
}

}  // namespace tribors::test
