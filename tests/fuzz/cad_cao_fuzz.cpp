// CAD import: ViSP .cao wireframes (points, lines, faces from lines or points, load() of other
// files, cylinders and circles noted), through tools::LoadCad (see cad_fuzz.hpp).
#include "tests/fuzz/cad_fuzz.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return tribors::fuzz::LoadCadInput("cao", data, size);
}
