#pragma once
/// The view-range options shared by `tribors render` and `tribors train`:
///   --azimuth A:B  --elevation A:B  --roll A:B  (degrees)  --distance MIN:MAX (metres)  --up AXIS
/// Values are validated with one-line errors naming the option and the value.

#include <cstdint>
#include <string>

#include "core/geometry/camera.hpp"
#include "core/wireframe/wireframe.hpp"
#include "tools/render/view_sampling.hpp"

namespace CLI {
class App;
}  // namespace CLI

namespace tribors::tools {

struct ViewRangeArgs {
  std::string azimuth, elevation, roll, distance;
  std::string up = "z";
  [[nodiscard]] bool any() const {
    return !azimuth.empty() || !elevation.empty() || !roll.empty() || !distance.empty();
  }
};

/// Registers the five options on `cmd`.
void AddViewRangeOptions(CLI::App* cmd, ViewRangeArgs* args);

/// --seed as an unsigned 64-bit decimal: "-1" and "18446744073709551616" were wrapped or
/// saturated to 2^64 - 1 (the same renders for different seeds); they are refused.
void AddSeedOption(CLI::App* cmd, std::uint64_t* seed, const std::string& help);

/// Throws CLI::ValidationError `--option: expected ..., got '...'`.
[[noreturn]] void BadOption(const std::string& option, const std::string& value,
                            const std::string& expected);
/// The same for a number, written as its shortest exact form (2.5, not 2.500000; 1e-300, not
/// 0.000000).
[[noreturn]] void BadOption(const std::string& option, double value, const std::string& expected);
/// A finite number, or BadOption(option, all, expected).
double ParseNumber(const std::string& option, const std::string& all, const std::string& s,
                   const std::string& expected);
/// `A:B` (or a single `A`, meaning A:A) with A <= B.
std::pair<double, double> ParseRange(const std::string& option, const std::string& value,
                                     const std::string& expected);
/// x, y, z, -x, -y or -z.
Eigen::Vector3d ParseUp(const std::string& value);

/// The angular ranges and the up axis, validated (the distance is left at its default).
ViewRange ParseViewAngles(const ViewRangeArgs& args);
/// Everything: angles, and the distance range from --distance or, when absent, from the model's
/// size (DefaultDistanceRange); the centre is the model's bounding-box centre.
ViewRange ResolveViewRange(const ViewRangeArgs& args, const Wireframe& model, const Camera& camera);

}  // namespace tribors::tools
