#pragma once
/// The CAD fuzz targets (cad_<format>_fuzz.cpp): tools::LoadCad, the importers' public entry,
/// on a file of the input's bytes named input.<format> (the extension picks the importer). Bad
/// input must be an InputError with a one-line message; what loads must be a usable wireframe.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_support.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/error.hpp"

namespace tribors::fuzz {

inline int LoadCadInput(const char* extension, const std::uint8_t* data, std::size_t size) {
  const std::string path = WriteScratchFile(std::string("input.") + extension, data, size);
  std::vector<std::string> notes;
  try {
    const Wireframe w = tools::LoadCad(path, {}, &notes);
    if (w.vertices.empty() || w.edges.empty()) __builtin_trap();
    for (const WireEdge& e : w.edges)
      if (e.a >= w.vertices.size() || e.b >= w.vertices.size()) __builtin_trap();
  } catch (const tools::InputError& e) {
    const std::string message = e.what();  // one line: `file:line: what is wrong`
    if (message.empty() || message.find('\n') != std::string::npos) __builtin_trap();
  }
  return 0;
}

}  // namespace tribors::fuzz
