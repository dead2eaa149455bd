// CAD import: STL meshes, ASCII and binary (told apart by content), through tools::LoadCad (see
// cad_fuzz.hpp).
#include "tests/fuzz/cad_fuzz.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return tribors::fuzz::LoadCadInput("stl", data, size);
}
