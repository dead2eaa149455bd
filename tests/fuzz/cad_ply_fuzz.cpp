// CAD import: PLY meshes, ASCII and binary little/big endian, through tools::LoadCad (see
// cad_fuzz.hpp).
#include "tests/fuzz/cad_fuzz.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return tribors::fuzz::LoadCadInput("ply", data, size);
}
