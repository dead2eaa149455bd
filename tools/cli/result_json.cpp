#include "tools/cli/result_json.hpp"

#include <cmath>

#include "tools/common/json_text.hpp"

namespace tribors::tools {
namespace {

double Round(double v, double q) {
  return std::round(v / q) * q;
}

}  // namespace

std::string JsonLine(const nlohmann::json& j) {
  return JsonText(j);
}

nlohmann::json ResultJson(const std::string& image, const Result& r, std::string_view object) {
  nlohmann::json j;
  j["image"] = image;
  j["status"] = ToString(r.status);
  if (r.status == Status::kMatch) {
    j["object"] = std::string(object);
    j["view_class"] = r.view_class;
    nlohmann::json R = nlohmann::json::array(), t = nlohmann::json::array();
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        R.push_back(Round(r.camera_from_model.R(a, b), 1e-9));
    for (int a = 0; a < 3; ++a)
      t.push_back(Round(r.camera_from_model.t[a], 1e-9));
    j["pose"] = {{"R", R}, {"t", t}};
    j["score"] = Round(r.score, 1e-4);
    j["evidence"] = Round(r.evidence, 1e-4);
    j["continuation"] = Round(r.continuation, 1e-4);
    j["lines_matched"] = r.lines_matched;
    j["residual_px"] = Round(r.residual_px, 1e-3);
    j["vertex_sigma_px"] = Round(r.vertex_sigma_px, 1e-3);
    j["edge_contrast"] = Round(r.edge_contrast, 1e-2);
  } else {
    j["reason"] = ToString(r.reason);
    if (r.hypotheses > 0 && r.lines_matched > 0) {  // what the best rejected hypothesis reached
      j["score"] = Round(r.score, 1e-4);
      j["evidence"] = Round(r.evidence, 1e-4);
      j["continuation"] = Round(r.continuation, 1e-4);
      j["lines_matched"] = r.lines_matched;
      j["residual_px"] = Round(r.residual_px, 1e-3);
    }
  }
  j["hypotheses"] = r.hypotheses;
  j["segments"] = r.segments;
  j["time_ms"] = Round(static_cast<double>(r.time_ns) * 1e-6, 1e-3);
  return j;
}

}  // namespace tribors::tools
