// PGM frames (`images:` camera URIs, drivers/camera/pgm.cpp): ParsePgm on the bytes as a whole
// file. A header that parses must describe exactly the samples that follow; every sample is read.
#include <cstddef>
#include <cstdint>

#include "drivers/camera/pgm.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  tribors::camera::PgmInfo info;
  char reason[160];
  if (tribors::camera::ParsePgm(data, size, &info, reason, sizeof reason) != 0) {
    if (reason[0] == '\0') __builtin_trap();
    return 0;
  }
  if (info.width < 1 || info.height < 1 || info.maxval < 1 || info.maxval > 65535 ||
      info.data_offset > size || size - info.data_offset != info.data_bytes())
    __builtin_trap();
  unsigned sum = 0;
  for (std::size_t i = info.data_offset; i < size; ++i)
    sum += data[i];
  return static_cast<int>(sum & 0u);
}
