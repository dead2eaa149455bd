#pragma once
/// JSON as text for output and for model metadata. Bytes that are not UTF-8 in a string (a file
/// named "cub\xe9.cao" in Latin-1, an image path such as "bad\xffname.pgm") are replaced by U+FFFD;
/// nlohmann's default dump() throws type_error 316 instead, which ended `train` after the whole
/// training with no model written, and `cad info --json`, `refine` and `detect` the same way.

#include <nlohmann/json.hpp>
#include <string>

namespace tribors::tools {

/// `indent` as nlohmann::json::dump(): -1 for one line.
inline std::string JsonText(const nlohmann::json& j, int indent = -1) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace tribors::tools
