#pragma once
/// Shared pieces of the cell tests (header-only; the test links tribors_firmware and
/// tribors_tools): a cube model trained once per build tree and cached there, a .trrec recording
/// of real ViSP cube frames, and config files written into the test's scratch directory.

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "drivers/camera/recording.hpp"
#include "firmware/cell_config.hpp"
#include "tests/support/cube_model.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/common/image_io.hpp"

namespace tribors::test {

/// The cube model (0.4..0.65 m, 80 directions, 8 renders per class), trained on first use and
/// cached under the build tree (atomic rename, so parallel tests never see a partial file).
inline std::string CachedCubeModel() {
  const std::string dir = std::string(TRIBORS_BINARY_DIR) + "/test-cache";
  const std::string path = dir + "/cube-0.65-80-8.trbm";
  if (std::filesystem::exists(path)) return path;
  std::filesystem::create_directories(dir);
  const CubeModel m = TrainCubeModel(0.65, 80, 8);
  const std::string tmp = path + ".tmp" + std::to_string(getpid());
  {
    std::ofstream out(tmp, std::ios::binary);
    out.write(reinterpret_cast<const char*>(m.bytes.data()),
              static_cast<std::streamsize>(m.bytes.size_bytes));
  }
  std::filesystem::rename(tmp, path);
  return path;
}

/// The real cube frame `index` (0..1000) of visp-images-data.
inline std::string CubeFramePath(int index) {
  char name[64];
  std::snprintf(name, sizeof name, "mbt/cube/image%04d.pgm", index);
  return VispPath(name);
}

/// A recording of cube frames first .. first+count-1 in TempDir(); frame ids are the frame
/// numbers, timestamps 40 ms apart.
inline std::string CubeRecording(int first, int count) {
  const std::string path =
      TempDir() + "/cube_" + std::to_string(first) + "_" + std::to_string(count) + ".trrec";
  if (std::filesystem::exists(path)) return path;
  camera::RecordingWriter w;
  const cv::Mat f0 = tools::ReadGrey(CubeFramePath(first));
  camera::RecordingMetadata meta{};
  if (w.open(path, f0.cols, f0.rows, camera::PixelFormat::kGrey8, meta) != 0) return "";
  for (int i = 0; i < count; ++i) {
    const cv::Mat f = tools::ReadGrey(CubeFramePath(first + i));
    if (w.write(f.data, static_cast<std::ptrdiff_t>(f.step), static_cast<std::uint64_t>(first + i),
                static_cast<std::int64_t>(i) * 40000000LL) != 0)
      return "";
  }
  w.close();
  return path;
}

/// The config the cell tests start from: camera `uri`, the ViSP cube's calibration and the cached
/// cube model, Modbus trigger on an ephemeral port, no time budget (every frame gets its full
/// search, so results do not depend on the machine's speed), no result log lines. `path` names
/// the config in messages. Each test sets what it is about on top of this.
inline cell::CellConfig CubeCellConfig(const std::string& path, const std::string& uri) {
  cell::CellConfig c;
  c.path = path;
  c.camera.uri = uri;
  c.calibration_file = DataPath("visp-cube/camera.yaml");
  c.model_files = {CachedCubeModel()};
  c.recognition.time_budget_ms = 0;
  c.trigger = cell::TriggerSource::kModbus;
  c.modbus.port = 0;
  c.log_results = false;
  return c;
}

/// Steps `cell` (a cell::Cell) until `done()` or `timeout_s` passes; false on the timeout.
template <typename CellT, typename Pred>
bool StepUntil(CellT& cell, Pred done, double timeout_s = 30) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    cell.Step();
  }
  return true;
}

/// Writes `text` to TempDir()/name and returns the path.
inline std::string WriteTextFile(const std::string& name, const std::string& text) {
  const std::string path = TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

}  // namespace tribors::test
