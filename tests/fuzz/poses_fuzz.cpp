// Poses files (`[frame] tx ty tz rx ry rz` lines: `tribors eval --truth`, `detect --verify-from`,
// `render --poses`): tools::ReadPoses on a file of the input's bytes. Bad input must be an
// InputError with a one-line message that starts with the file's path. Every pose read must be
// usable: a finite translation, a rotation matrix that is orthonormal with determinant +1, and
// frame numbers >= 0 that are each given once.
#include <cstddef>
#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_support.hpp"
#include "tools/common/error.hpp"
#include "tools/render/view_sampling.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = tribors::fuzz::WriteScratchFile("poses.txt", data, size);
  try {
    const std::vector<tribors::tools::PoseRecord> poses = tribors::tools::ReadPoses(path);
    if (poses.empty()) __builtin_trap();
    std::set<int> frames;
    for (const tribors::tools::PoseRecord& p : poses) {
      const Eigen::Matrix3d& R = p.camera_from_model.R;
      if (!p.camera_from_model.t.allFinite() || !R.allFinite()) __builtin_trap();
      if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-9) __builtin_trap();
      if (R.determinant() < 0.5) __builtin_trap();
      if (p.frame < 0 || !frames.insert(p.frame).second) __builtin_trap();
    }
  } catch (const tribors::tools::InputError& e) {
    const std::string message = e.what();
    if (message.rfind(path, 0) != 0 || message.find('\n') != std::string::npos) __builtin_trap();
  }
  return 0;
}
