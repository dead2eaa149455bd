// Model files (.trbm): ModelView::Open, the zero-copy validating loader, on the bytes as given,
// then once more with the header's file_size and payload CRC-32 made to match (so mutations
// reach the section table and the record checks behind the CRC). A model that opens goes
// through what the cell and the tools do with it: the wireframe of every object, a Recognizer
// for a 640x480 camera (tribors-cell's BuildBrain) and the owned copy that must open again
// (ToModelData -> Serialize, `tribors refine`).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "core/clock.hpp"
#include "core/geometry/camera.hpp"
#include "core/model/model_format.hpp"
#include "core/model/model_view.hpp"
#include "core/model/model_wireframe.hpp"
#include "core/model/model_writer.hpp"
#include "core/recognizer.hpp"
#include "tests/fuzz/fuzz_support.hpp"

namespace {

using tribors::model::FileHeader;

void Exercise(const std::uint8_t* data, std::size_t size) {
  // ModelView needs 8-byte aligned bytes, as an mmap gives it.
  std::vector<std::uint64_t> words((size + 7) / 8);
  if (size > 0) std::memcpy(words.data(), data, size);
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(words.data());
  tribors::model::ModelView view;
  std::string error;
  if (!view.Open({bytes, size}, &error)) {
    if (error.empty() || view.is_open()) __builtin_trap();  // a failure must say why
    return;
  }
  for (std::size_t i = 0; i < view.objects().size(); ++i) {
    const tribors::Wireframe w = tribors::model::ToWireframe(view, i);
    if (w.vertices.size() != view.objects()[i].vertex_count) __builtin_trap();
  }
  // The demo's camera (tests/data/visp-cube/camera.yaml); models of another size are refused.
  const tribors::Camera camera(640, 480, 547.7, 547.7, 320.0, 240.0);
  tribors::FrozenClock clock;
  tribors::Recognizer recognizer(view, camera, {}, {}, clock);
  if (!recognizer.ok() && recognizer.error().empty()) __builtin_trap();

  const tribors::model::SerializedModel again =
      tribors::model::Serialize(tribors::model::ToModelData(view));
  tribors::model::ModelView reopened;
  if (!reopened.Open({again.data(), again.size_bytes}, &error)) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Exercise(data, size);
  if (size >= sizeof(FileHeader)) {
    std::vector<std::uint8_t> fixed(data, data + size);
    const std::uint64_t file_size = size;
    std::memcpy(fixed.data() + offsetof(FileHeader, file_size), &file_size, sizeof file_size);
    tribors::fuzz::PatchCrc(fixed.data(), size, sizeof(FileHeader), size,
                            offsetof(FileHeader, payload_crc32));
    Exercise(fixed.data(), size);
  }
  return 0;
}
