// Feature logs (.trfl, `tribors detect --features`, read by `tribors refine`): LoadFeatureLog on
// a file of the input's bytes, with and without accepting a truncated tail. A second pass makes
// the header CRC and the CRCs of every record that fits match, so mutations reach the record
// checks behind them. Bad input must be an InputError; every frame read must pass
// FeatureFrameError (the writer's own check).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_support.hpp"
#include "tools/common/error.hpp"
#include "tools/refine/feature_log.hpp"

namespace {

using tribors::tools::FeatureLogHeader;
using tribors::tools::FeatureRecordHeader;

void Exercise(const std::uint8_t* data, std::size_t size) {
  const std::string path = tribors::fuzz::WriteScratchFile("input.trfl", data, size);
  for (const bool allow_truncated_tail : {true, false}) {
    std::vector<std::string> notes;
    try {
      const tribors::tools::FeatureLog log =
          tribors::tools::LoadFeatureLog(path, allow_truncated_tail, &notes);
      for (const tribors::tools::FeatureFrame& f : log.frames)
        if (!tribors::tools::FeatureFrameError(f).empty()) __builtin_trap();
    } catch (const tribors::tools::InputError& e) {
      if (std::string(e.what()).empty()) __builtin_trap();
    }
  }
}

/// The header CRC, then the header and payload CRCs of each record whose size field fits.
void FixCrcs(std::vector<std::uint8_t>* bytes) {
  std::uint8_t* p = bytes->data();
  const std::size_t size = bytes->size();
  tribors::fuzz::PatchCrc(p, size, 0, offsetof(FeatureLogHeader, header_crc),
                          offsetof(FeatureLogHeader, header_crc));
  std::size_t at = sizeof(FeatureLogHeader);
  while (size - at >= sizeof(FeatureRecordHeader)) {
    FeatureRecordHeader rh;
    std::memcpy(&rh, p + at, sizeof rh);
    if (rh.record_bytes < sizeof rh || rh.record_bytes > size - at) break;
    tribors::fuzz::PatchCrc(p, size, at + sizeof rh, at + rh.record_bytes,
                            at + offsetof(FeatureRecordHeader, payload_crc));
    tribors::fuzz::PatchCrc(p, size, at, at + offsetof(FeatureRecordHeader, header_crc),
                            at + offsetof(FeatureRecordHeader, header_crc));
    at += rh.record_bytes;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Exercise(data, size);
  if (size >= sizeof(FeatureLogHeader)) {
    std::vector<std::uint8_t> fixed(data, data + size);
    FixCrcs(&fixed);
    Exercise(fixed.data(), fixed.size());
  }
  return 0;
}
