// The cell configuration (TOML through toml++, then our validation): ParseCellConfig on the
// input as the text of a config file. Nothing is opened (camera URIs are only checked for
// syntax). A refusal must be one line (no control character, whatever the input's keys and
// strings hold) naming the file and a line; an accepted config is parsed again and must give
// the same result.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/util/printable.hpp"
#include "firmware/cell_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  tribors::cell::CellConfig config;
  std::string error;
  if (!tribors::cell::ParseCellConfig(text, "fuzz.toml", "/nonexistent/etc", &config, &error)) {
    if (error.rfind("fuzz.toml:", 0) != 0) __builtin_trap();
    if (tribors::FirstControl(error) != std::string::npos) __builtin_trap();
    return 0;
  }
  tribors::cell::CellConfig again;
  if (!tribors::cell::ParseCellConfig(text, "fuzz.toml", "/nonexistent/etc", &again, &error) ||
      again.model_files != config.model_files || again.camera.uri != config.camera.uri)
    __builtin_trap();
  return 0;
}
