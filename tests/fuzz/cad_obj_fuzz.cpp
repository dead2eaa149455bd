// CAD import: Wavefront OBJ meshes, through tools::LoadCad (see cad_fuzz.hpp).
#include "tests/fuzz/cad_fuzz.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return tribors::fuzz::LoadCadInput("obj", data, size);
}
