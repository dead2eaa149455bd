// Calibration files (tools::LoadCalibration: tools/common/opencv_storage's reader, then our field
// checks). Two modes, by byte 0:
// - bit 7 set: the other bytes are the file, as they are: any text or binary garbage. This is
//   what OpenCV 4.6's own parsers could not take (they crashed and hung, tests/fuzz/README.md),
//   and why tribors reads these files itself.
// - bit 7 clear: the bytes describe a well-formed YAML or XML document
//   (tests/fuzz/calibration_document.hpp), so that the field checks get exercised: which keys are
//   there, of which kind (integer, real incl. NaN and infinities, string, sequence, mapping,
//   opencv-matrix of any size, type and data count), in which order.
// Bad input must be an InputError with a one-line message; an accepted calibration must be a
// valid camera.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "tests/fuzz/calibration_document.hpp"
#include "tests/fuzz/fuzz_support.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const bool raw = size > 0 && (data[0] & 0x80) != 0;
  const std::string text = raw ? std::string(reinterpret_cast<const char*>(data) + 1, size - 1)
                               : tribors::fuzz::calibration::Generate(data, size);
  const std::string path = tribors::fuzz::WriteScratchFile(
      "input.yaml", reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
  static const bool print = std::getenv("TRIBORS_FUZZ_PRINT") != nullptr;  // to see the documents
  if (print) std::fprintf(stderr, "%s", text.c_str());
  try {
    const tribors::Camera camera = tribors::tools::LoadCalibration(path);
    std::string why;
    if (!camera.IsValid(&why)) __builtin_trap();
    if (print) std::fprintf(stderr, "-> camera %dx%d\n", camera.width(), camera.height());
  } catch (const tribors::tools::InputError& e) {
    const std::string message = e.what();
    if (message.empty() || message.find('\n') != std::string::npos) __builtin_trap();
    if (print) std::fprintf(stderr, "-> %s\n", message.c_str());
  }
  return 0;
}
