#pragma once
/// One recognition result as JSON, the object `tribors detect` prints per image and `tribors eval`
/// lists per frame and per false accept: status, pose (x_cam = R x_model + t), what the verifier
/// measured (score, evidence, continuation, lines matched, residual; for a reject, what its best
/// hypothesis reached), hypotheses verified, segments and time.

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "core/recognizer.hpp"

namespace tribors::tools {

/// One line of JSON; bytes that are not UTF-8 (an image path such as "bad\xffname.pgm") are
/// replaced by U+FFFD instead of ending the run with a json type_error (316).
std::string JsonLine(const nlohmann::json& j);

/// `object` is the matched object's name (ignored for a reject).
nlohmann::json ResultJson(const std::string& image, const Result& r, std::string_view object);

}  // namespace tribors::tools
